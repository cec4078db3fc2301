#!/usr/bin/env bash
# Fails when a global symbol is defined in objects built for two different -march settings (issue 22):
# the linker keeps one copy of a weak template symbol (Eigen, PCL, std), so callers built for one ISA
# would run the other's code (Eigen's packet sizes and buffers differ). The PCL files are built for
# x86-64 inside objects whose weak copies are local (recon_private_isa, cmake/recon_helpers.cmake).
#   bash tests/reliability/isa_symbols_check.sh BUILD_DIR [NM=nm]
# Reads BUILD_DIR/compile_commands.json (object and last -march of every compiled file); a
# <target>_private_isa.dir/ object is checked as the partial link <target>_private_isa.o it goes into.
# Unique data (nm type u: statics of inline functions; made weak in a private object, listed in its
# .shared file) is shared on purpose: one instance, and its layout does not depend on the ISA.
# First it checks itself on two tiny files (the clash must be found, and not after the partial link).
set -euo pipefail
build=$(cd "${1:?usage: isa_symbols_check.sh BUILD_DIR [NM]}" && pwd)
nm=${2:-nm}
here=$(cd "$(dirname "$0")" && pwd)

# clashes LIST: LIST has lines "object march"; prints "symbol march1 march2 ..." for each symbol
# defined globally (not U, not u) in objects of more than one march.
clashes() {
  local list=$1 obj march
  while read -r obj march; do
    [ -f "$obj" ] || continue
    local shared=/dev/null
    [ -f "$obj.shared" ] && shared=$obj.shared
    "$nm" --defined-only --extern-only -P "$obj" |
      awk -v m="$march" -v sf="$shared" 'FILENAME == sf {skip[$1] = 1; next}
                                         $2 != "u" && $2 != "U" && !($1 in skip) {print $1, m}' "$shared" -
  done < "$list" | sort -u | awk '{a[$1] = a[$1] " " $2; n[$1]++} END {for (s in n) if (n[s] > 1) print s a[s]}'
}

self_test() {
  local d
  d=$(mktemp -d)
  trap 'rm -rf "$d"' RETURN
  printf 'template <int N> int f(int x) { return x + N; }\n' > "$d/t.h"
  printf '#include "t.h"\nint a(int x) { return f<3>(x); }\n' > "$d/a.cc"
  printf '#include "t.h"\nint b(int x) { return f<3>(x); }\n' > "$d/b.cc"
  c++ -O0 -march=x86-64 -c "$d/a.cc" -o "$d/a.o"
  c++ -O0 -march=x86-64-v3 -c "$d/b.cc" -o "$d/b.o"
  printf '%s x86-64\n%s x86-64-v3\n' "$d/a.o" "$d/b.o" > "$d/list"
  if ! clashes "$d/list" | grep -q '^_Z1fILi3EEii '; then
    echo "self-test FAILED: f<3> defined for two ISAs was not found"
    return 1
  fi
  cmake -DOUT="$d/a_private.o" -DLD=ld -DNM="$nm" -DOBJCOPY=objcopy "-DOBJECTS=$d/a.o" \
    -P "$here/../../cmake/private_isa_object.cmake"
  printf '%s x86-64\n%s x86-64-v3\n' "$d/a_private.o" "$d/b.o" > "$d/list"
  if [ -n "$(clashes "$d/list")" ]; then
    echo "self-test FAILED: a clash is left after the partial link: $(clashes "$d/list")"
    return 1
  fi
  echo "self-test: a template built for two ISAs is found, and not once one object's copy is private"
}
self_test

cc=$build/compile_commands.json
[ -f "$cc" ] || { echo "FAILED: $cc not found (CMAKE_EXPORT_COMPILE_COMMANDS)"; exit 1; }
list=$(mktemp)
trap 'rm -f "$list"' EXIT
# "directory" comes before "command" in each entry; the object follows -o.
awk '/"directory":/ {d = $0; sub(/.*"directory": "/, "", d); sub(/".*/, "", d)}
     /"command":/ {
       o = $0; sub(/.* -o /, "", o); sub(/ .*/, "", o)
       m = "default"; c = $0
       while (match(c, /-march=[^ ]+/)) { m = substr(c, RSTART + 7, RLENGTH - 7); c = substr(c, RSTART + RLENGTH) }
       if (o !~ /^\//) o = d "/" o
       if (match(o, /\/CMakeFiles\/[^\/]+_private_isa\.dir\//)) {
         t = substr(o, RSTART + 12, RLENGTH - 17); o = substr(o, 1, RSTART) t "_private_isa.o"
       }
       print o, m
     }' "$cc" | sort -u > "$list"
objects=0
while read -r obj march; do [ -f "$obj" ] && objects=$((objects + 1)); done < "$list"
echo "objects built: $objects of $(wc -l < "$list") compiled files; per -march: $(awk '{print $2}' "$list" | sort | uniq -c | tr -s ' \n' ' ')"
[ "$objects" -gt 0 ] || { echo "FAILED: no object built under $build"; exit 1; }
found=$(clashes "$list")
if [ -n "$found" ]; then
  echo "FAILED: $(printf '%s\n' "$found" | wc -l) global symbols defined for more than one -march, e.g.:"
  printf '%s\n' "$found" | head -10 | c++filt
  exit 1
fi
echo "no global symbol is defined for two ISAs"

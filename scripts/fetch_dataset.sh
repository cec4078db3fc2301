#!/usr/bin/env bash
# One data set of config/datasets/catalog.tsv by name (Makefile.datasets): fetched from MIRROR (a
# folder or URL holding the archive's file name) or its origin, checked against the SHA-256 of the
# catalog, unpacked into DATA_DIR/NAME/ (atomically: a failed run leaves nothing there) and given a
# ready job DATA_DIR/NAME.yaml with one session per folder of the source's layout.
#   scripts/fetch_dataset.sh NAME CATALOG DATA_DIR [MIRROR] [SHA256]
# Exit codes as recon's: 2 an unknown name, 3 no recorded SHA-256, a mismatch or a failed download.
set -euo pipefail
name=$1 catalog=$2 data=$3 mirror=${4:-} given_sha=${5:-}
row=$(awk -F'\t' -v n="$name" '!/^#/ && $1 == n' "$catalog")
if [ -z "$row" ]; then
  echo "error: no data set '$name' in $catalog; data sets: $(awk -F'\t' '!/^#/ && NF { printf "%s ", $1 }' "$catalog")" >&2
  exit 2
fi
IFS=$'\t' read -r _ source url sha <<<"$row"
# SHA256= stands in for a value the catalog lacks; it never overrides a recorded one.
if [ -n "$given_sha" ]; then
  if [ "$sha" != "-" ] && [ "$given_sha" != "$sha" ]; then
    echo "error: $name: SHA256=$given_sha differs from the value recorded in $catalog ($sha); refusing" >&2
    exit 3
  fi
  sha=$given_sha
fi
if [ "$sha" = "-" ]; then
  echo "error: $name: no SHA-256 recorded in $catalog; refusing to unpack unverified data (measure it on a" \
       "trusted download and record it there, or give SHA256=...)" >&2
  exit 3
fi
file=$(basename "$url")
mkdir -p "$data"
archive=$data/$file
if [ ! -f "$archive" ] || ! echo "$sha  $archive" | sha256sum --quiet -c - >/dev/null 2>&1; then
  src=$url
  [ -n "$mirror" ] && src=${mirror%/}/$file
  if [ -f "$src" ]; then cp "$src" "$archive.part"; else curl -fL --retry 2 -o "$archive.part" "$src" || {
    rm -f "$archive.part"; echo "error: $name: cannot download $src" >&2; exit 3; }; fi
  got=$(sha256sum "$archive.part" | cut -d' ' -f1)
  if [ "$got" != "$sha" ]; then
    rm -f "$archive.part"
    echo "error: $name: $src: SHA-256 mismatch (expected $sha, got $got); nothing unpacked" >&2
    exit 3
  fi
  mv "$archive.part" "$archive"
fi
tmp=$data/.$name.tmp.$$
rm -rf "$tmp" && mkdir -p "$tmp"
trap 'rm -rf "$tmp"' EXIT
case "$file" in
  *.zip) unzip -q "$archive" -d "$tmp" ;;
  *) tar xzf "$archive" -C "$tmp" ;;
esac
# 7-Scenes ships each sequence as a zip inside the scene's zip.
find "$tmp" -name 'seq-*.zip' -print0 | while IFS= read -r -d '' z; do unzip -q "$z" -d "$(dirname "$z")" && rm "$z"; done
case "$source" in
  tum) marker='-name rgb.txt -o -name associations.txt' ;;
  sevenscenes) marker='-name frame-*.depth.png' ;;
  uos) marker='-name scan*.3d' ;;
  *) echo "error: $name: source '$source' has no session layout here" >&2; exit 2 ;;
esac
# shellcheck disable=SC2086
sessions=$(find "$tmp" -type f \( $marker \) -printf '%h\n' | sort -u)
[ -n "$sessions" ] || { echo "error: $name: $archive holds no $source session" >&2; exit 3; }
rm -rf "${data:?}/$name" && mv "$tmp" "$data/$name"
trap - EXIT
{
  echo "# $name ($url, SHA-256 $sha): written by make -f Makefile.datasets $name"
  echo "schema_version: 1"
  echo "job: {name: $name, workspace: ../workspace/$name}"
  echo "sessions:"
  for dir in $sessions; do
    rel=$name${dir#"$tmp"}
    session=$(echo "$rel" | tr -c 'A-Za-z0-9_\n' '_')
    echo "  - {name: $session, source: $source, path: $rel}"
  done
} >"$data/$name.yaml"
echo "fetched $data/$name ($(echo "$sessions" | wc -l) sessions), job $data/$name.yaml"

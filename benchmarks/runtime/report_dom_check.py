#!/usr/bin/python3
"""The checks of tests/e2e/report_test.cc on any workspace's report pages, for the figures of a real
job (the test runs them on a synthetic one): headless Chromium loads each page with a probe script
appended to a copy, every <img> must have loaded (naturalWidth > 0), and every table cell with a
data-key must show that value of the page's metrics.json (x data-scale, rounded to data-decimals)
or a dash when it is null.
  /usr/bin/python3 benchmarks/runtime/report_dom_check.py WORKSPACE [SESSION ...]
"""
import json, os, re, subprocess, sys, tempfile

PROBE = ("<pre id=\"imgcheck\"></pre><script>window.addEventListener('load', function() {"
         "var out = ''; document.querySelectorAll('img').forEach(function(i) {"
         "out += 'IMG ' + i.getAttribute('src') + ' ' + i.naturalWidth + ' ' + i.naturalHeight + '\\n'; });"
         "document.getElementById('imgcheck').textContent = out + 'DONE'; });</script>")


def at(j, pointer):
    for k in pointer.strip('/').split('/'):
        try:
            j = j[int(k)] if isinstance(j, list) else j[k]
        except (KeyError, IndexError, TypeError, ValueError):
            return None
    return j


def check(page, profile):
    html = open(page).read()
    i = html.rfind('</body>')
    probe_page = os.path.join(os.path.dirname(page), 'index_check.html')
    open(probe_page, 'w').write(html[:i] + PROBE + html[i:])
    try:
        dom = subprocess.run(['chromium', '--headless', '--no-sandbox', '--disable-gpu', '--allow-file-access-from-files',
                              '--virtual-time-budget=5000', '--user-data-dir=' + profile, '--dump-dom',
                              'file://' + os.path.abspath(probe_page)], capture_output=True, text=True).stdout
    finally:
        os.remove(probe_page)
    images = re.findall(r'IMG (\S+) (\d+) (\d+)', dom)
    metrics = json.load(open(os.path.join(os.path.dirname(page), 'metrics.json')))
    numbers = nulls = bad = 0
    for key, scale, decimals, text in re.findall(
            r'<td[^>]*data-key="([^"]+)"[^>]*data-scale="([^"]+)"[^>]*data-decimals="(\d+)"[^>]*>([^<]*)</td>', dom):
        v = at(metrics, key)
        if v is None:
            nulls += text == '\u2013'
            bad += text != '\u2013'
        elif abs(float(text) - v * float(scale)) <= 0.5 * 10 ** -int(decimals) + 1e-9:
            numbers += 1
        else:
            bad += 1
            print('MISMATCH %s: page %s, metrics.json %s' % (key, text, v))
    loaded = sum(int(w) > 0 for _, w, _ in images)
    print('%s: %d of %d images loaded; %d number cells equal metrics.json, %d null cells shown as a dash, '
          '%d mismatches' % (page, loaded, len(images), numbers, nulls, bad))
    return loaded == len(images) and bad == 0 and 'DONE' in dom


def main():
    ws = sys.argv[1]
    sessions = sys.argv[2:] or [s['session'] for s in json.load(open(os.path.join(ws, 'report/metrics.json')))['sessions']]
    with tempfile.TemporaryDirectory() as profile:
        ok = check(os.path.join(ws, 'report/index.html'), profile)
        for s in sessions:
            ok &= check(os.path.join(ws, s, 'report/index.html'), profile)
    sys.exit(0 if ok else 1)


main()

#!/usr/bin/python3
"""The HTML report in a real browser: headless Chromium (Debian's chromium, WebGL by
SwiftShader) loads the page from a file.

  html_report_test.py METRO METRO_GEN CASE WORKDIR

CASE bunny: bunny <-> res3 with -s (../shared/datasets; exit 77, skipped, without them).
CASE run: a generated sphere against its coarse version, -o run.h5, then
`query run.h5 report --html`, whole and with --html-faces (simplified).
Each page: no console message at all, the script ran to its end, the screenshot's canvas
has more than 1,000 distinct colours and its first histogram coloured bars, and every figure in the page
(data-key / data-value) equals the JSON report's, as its text shows it to 6 digits.
"""
import json
import os
import re
import struct
import subprocess
import sys
import zlib

METRO, GEN, CASE, WORK = sys.argv[1:5]
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(ROOT, '..', 'shared', 'datasets')
failures = []


def check(ok, what):
    if not ok:
        failures.append(what)
        print('FAIL:', what)


def run(*args):
    r = subprocess.run(list(args), capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f'{args[0]} failed ({r.returncode}): {r.stderr}')
    return r


def chromium(page, *mode):
    """Chromium's stderr console lines and stdout, for --dump-dom or --screenshot."""
    r = subprocess.run(['chromium', '--headless', '--no-sandbox', '--enable-unsafe-swiftshader',
                        '--use-angle=swiftshader', '--window-size=1280,2400', '--virtual-time-budget=5000',
                        '--enable-logging=stderr', '--v=0', *mode, 'file://' + os.path.abspath(page)],
                       capture_output=True, text=True, timeout=120, cwd=WORK)
    console = [l for l in r.stderr.splitlines() if ':CONSOLE' in l]
    return console, r.stdout


def png_rgb(path):
    """(width, height, rows of RGB bytes) of an 8-bit RGB or RGBA PNG."""
    data = open(path, 'rb').read()
    assert data[:8] == b'\x89PNG\r\n\x1a\n', path
    pos, idat, w = 8, b'', 0
    while pos < len(data):
        n, kind = struct.unpack('>I4s', data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b'IHDR':
            w, h, depth, ctype = struct.unpack('>IIBB', body[:10])
            assert depth == 8 and ctype in (2, 6), (depth, ctype)
            bpp = 3 if ctype == 2 else 4
        elif kind == b'IDAT':
            idat += body
        pos += 12 + n
    raw = zlib.decompress(idat)
    stride = w * bpp
    rows, prev = [], bytearray(stride)
    for y in range(h):
        f, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - bpp] if i >= bpp else 0
            b, c = prev[i], (prev[i - bpp] if i >= bpp else 0)
            if f == 1: line[i] = (line[i] + a) & 255
            elif f == 2: line[i] = (line[i] + b) & 255
            elif f == 3: line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line[j] for j in range(stride) if j % bpp < 3))
        prev = line
    return w, h, rows


def lookup(report, key):
    """The JSON value at a dotted key (percentile keys hold dots: "99.9")."""
    node, parts = report, key.split('.')
    i = 0
    while i < len(parts):
        for j in range(len(parts), i, -1):  # the longest key that exists
            k = '.'.join(parts[i:j])
            if isinstance(node, list) and k.isdigit() and int(k) < len(node):
                node, i = node[int(k)], j
                break
            if isinstance(node, dict) and k in node:
                node, i = node[k], j
                break
        else:
            return None
    return node


def six(v):
    return float('%.6g' % v)


def check_page(page, report, name, simplified=None):
    console, dom = chromium(page, '--dump-dom')
    check(not console, f'{name}: console messages: {console[:3]}')
    check('data-ready="yes"' in dom, f'{name}: the page script did not run to its end')
    figures = re.findall(r'data-key="([^"]+)" data-value="([^"]+)"[^>]*>([^<]*)<', dom)
    check(len(figures) > 40, f'{name}: only {len(figures)} figures in the page')
    for key, value, text in figures:
        want = lookup(report, key)
        if not isinstance(want, (int, float)) or isinstance(want, bool):
            check(False, f'{name}: {key} is not a number of the JSON')
            continue
        check(float(value) == want, f'{name}: {key} = {value} in the page, {want!r} in the JSON')
        shown = float(text.replace(',', '')) if text not in ('\u2014',) else None
        check(shown is not None and (shown == want or six(shown) == six(want)), f'{name}: {key} shown as {text!r}, JSON {want!r}')
    bars = len(re.findall(r'<rect ', dom))
    check(bars >= 10, f'{name}: {bars} histogram bars')
    check(len(re.findall(r'class="histogram"', dom)) == (2 if report.get('backward') else 1), f'{name}: histograms')
    info = json.loads(re.search(r'<script type="application/json" id="mesh-info">(.*?)</script>', dom).group(1))
    if simplified is not None:
        check(info['simplified'] == (simplified > 0), f'{name}: simplified {info["simplified"]}')
        if simplified:
            check(0 < info['faces'] <= simplified, f'{name}: {info["faces"]} faces shown, budget {simplified}')
            check('Simplified for the browser' in dom, f'{name}: the page does not say it is simplified')
    rects = {m.group(1): [int(x) for x in m.group(2).split(',')]
             for m in re.finditer(r'id="(canvas|histogram-plots)"[^>]*data-rect="([\d,]+)"', dom)}
    check(set(rects) == {'canvas', 'histogram-plots'}, f'{name}: the canvas and histogram rectangles: {sorted(rects)}')
    png = os.path.join(WORK, name + '.png')
    console, _ = chromium(page, '--screenshot=' + png)
    check(not console, f'{name}: console messages on the screenshot: {console[:3]}')
    w, h, rows = png_rgb(png)

    def pixels(rect):
        x0, y0, cw, ch = rect
        for y in range(max(0, y0), min(h, y0 + ch)):
            row = rows[y]
            for x in range(max(0, x0), min(w, x0 + cw)):
                yield row[3 * x:3 * x + 3]
    colours = set(pixels(rects.get('canvas', [0, 0, 0, 0])))
    check(len(colours) > 1000, f'{name}: {len(colours)} distinct colours in the canvas')
    # The first histogram in the screenshot: bars in the ramp's saturated colours.
    bar_pixels = sum(1 for p in pixels(rects.get('histogram-plots', [0, 0, 0, 0])) if max(p) - min(p) > 150)
    check(bar_pixels > 2000, f'{name}: {bar_pixels} coloured pixels in the histogram')
    print(f'{name}: {len(figures)} figures, {bars} bars, {len(colours)} colours in the canvas, {bar_pixels} in the histogram, '
          f'{info["faces"]} faces shown of {info["source_faces"]}')


os.makedirs(WORK, exist_ok=True)
if CASE == 'bunny':
    a = os.path.join(DATA, 'stanford_bunny', 'reconstruction', 'bun_zipper.ply')
    b = os.path.join(DATA, 'stanford_bunny', 'reconstruction', 'bun_zipper_res3.ply')
    if not os.path.exists(a):
        print('no ../shared/datasets: skipped')
        sys.exit(77)
    page, js = os.path.join(WORK, 'bunny.html'), os.path.join(WORK, 'bunny.json')
    run(METRO, a, b, '-s', '--html', page, '--json', js, '-q', '--no-progress')
    check_page(page, json.load(open(js)), 'bunny', simplified=0)
else:
    a, b = os.path.join(WORK, 'sphere.ply'), os.path.join(WORK, 'sphere_coarse.ply')
    run(GEN, 'sphere', '--faces', '20000', '--noise', '0.002', '--coarse-faces', '800', '--coarse', b, '-o', a)
    h5 = os.path.join(WORK, 'run.h5')
    run(METRO, a, b, '-s', '-o', h5, '-q', '--no-progress', '-n', '200000')
    js = os.path.join(WORK, 'run.json')
    run(METRO, 'query', h5, 'summary', '--json', js)
    report = json.load(open(js))
    page = os.path.join(WORK, 'run.html')
    run(METRO, 'query', h5, 'report', '--html', page, '--no-progress')
    check_page(page, report, 'run', simplified=0)
    small = os.path.join(WORK, 'run_small.html')
    run(METRO, 'query', h5, 'report', '--html', small, '--html-faces', '3000', '--no-progress')
    check_page(small, report, 'run_small', simplified=3000)
    check(os.path.getsize(small) < os.path.getsize(page), 'the simplified page is not smaller')
    check(not [f for f in os.listdir(WORK) if f.endswith('.part')], 'a .part file left behind')
sys.exit(1 if failures else 0)

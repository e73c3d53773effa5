#!/usr/bin/env bash
# Checks that MeshLab (Debian's meshlab package) opens metro's colour outputs, and takes the
# pictures of docs/images/. Needs: apt-get install -y meshlab xvfb xauth x11-apps xdotool netpbm
#
#   scripts/meshlab_pictures.sh [WORKDIR]     (default /tmp/metro-meshlab)
#
# The check: meshlabserver loads each file and saves it again as PLY with the attribute
# kept (-m vc: vertex colours, -m wt: wedge texture coordinates); the script then compares
# the saved colours / UVs with metro's, byte for byte. The pictures: the MeshLab GUI on a
# virtual X display (Xvfb), the file given on its command line, the root window grabbed
# with xwd and its 3D view cropped.
#
# Debian 12's MeshLab 2020.09 aborts on every OBJ file, whoever wrote it (an assertion in
# vcglib's import_obj.h: Debian bug 1054006, MeshLab issue 1270), so the textured meshes
# are checked in their PLY form (TextureFile comment, per-face texcoord).
set -euo pipefail
cd "$(dirname "$0")/.."
B=${B:-build}
repo=$PWD
M=$repo/$B/metro
work=${1:-/tmp/metro-meshlab}
D=$repo/../shared/datasets/stanford_dragon
mkdir -p "$work" docs/images
cd "$work"
"$M" "$D/dragon_vrip.ply" "$D/dragon_vrip_res3.ply" -o dragon.h5 -q --no-progress > /dev/null
top=0.0004  # fixes the ramp's top (like -e) so that the variation below 0.3% of the diagonal shows
"$M" query dragon.h5 colorize --out color.ply --max-error $top
"$M" query dragon.h5 colorize --out tex.ply --mode texture --max-error $top
"$M" query dragon.h5 colorize --out stex.ply --mode signed-texture --max-error $top

for f in color tex stex; do
  mask=wt
  [ $f = color ] && mask=vc
  xvfb-run -a meshlabserver -i $f.ply -o ml_$f.ply -m $mask > ml_$f.log 2>&1
  grep "loaded has" ml_$f.log
done
/usr/bin/python3 - << 'EOF'
import numpy as np, sys
def body(p):
    b = open(p, 'rb').read()
    return b[b.index(b'end_header\n') + 11:]
nv = 437645
ours = np.frombuffer(body('color.ply')[:nv * 19], dtype=[('p', '<f4', 3), ('c', 'u1', 3), ('q', '<f4')])
ml = np.frombuffer(body('ml_color.ply')[:nv * 16], dtype=[('p', '<f4', 3), ('c', 'u1', 4)])
ok = (ours['p'] == ml['p']).all() and (ours['c'] == ml['c'][:, :3]).all()
print('vertex colours as MeshLab saves them equal metro\'s:', ok)
for f in ('tex', 'stex'):
    same = body(f + '.ply') == body('ml_' + f + '.ply')
    print(f'{f}: faces, UVs and page numbers as MeshLab saves them equal metro\'s:', same)
    ok = ok and same
sys.exit(0 if ok else 1)
EOF

Xvfb :97 -screen 0 1280x960x24 > /dev/null 2>&1 &
xvfb=$!
trap 'kill $xvfb 2> /dev/null || true' EXIT
sleep 2
for f in color tex stex; do
  DISPLAY=:97 meshlab $f.ply > gui_$f.log 2>&1 &
  pid=$!
  for _ in $(seq 60); do grep -q "All files opened" gui_$f.log && break; sleep 1; done
  sleep 10  # first frames with software OpenGL
  grep "Opened mesh" gui_$f.log
  DISPLAY=:97 xwd -root -silent | xwdtopnm 2> /dev/null | pnmcut -left 2 -top 74 -width 430 -height 514 |
    pnmtopng -compression 9 > "$repo/docs/images/dragon_$f.png"
  kill $pid
  wait $pid 2> /dev/null || true
done
echo "pictures in docs/images/"

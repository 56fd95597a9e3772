#!/usr/bin/env bash
# `ivga view` tested as a person would use it: lights the fixture room,
# starts a virtual X server (Xvfb), opens the viewer in it on whatever
# adapter wgpu finds (lavapipe on a machine without a GPU), waits for the
# first frame, takes a screenshot of the window, presses keys with xdotool
# (2: indirect light, 1: direct, 3: both, P: probe view, T: tile residency,
# H: help), screenshots after each, quits with Esc, and checks the pictures
# with tools/dev/view_check.py against `ivga render` of the same camera
# (its docstring gives the bounds and why).
#
# Usage: tools/dev/view-smoke.sh [OUT_DIR]   (default target/view-smoke,
# replaced). IVGA names the binary (default target/debug/ivga, built
# first if missing). Needs Xvfb (xvfb), xdotool, ImageMagick's import and
# convert, and the numpy venv of tools/setup/python.sh. Exit status 0 when
# every check passes; the screenshots stay in OUT_DIR.
set -euo pipefail
cd "$(dirname "$0")/../.."

out=${1:-target/view-smoke}
ivga=${IVGA:-target/debug/ivga}
size=480
display=${VIEW_SMOKE_DISPLAY:-:99}
scene=fixtures/scenes/room.toml

for tool in Xvfb xdotool import convert; do
    command -v "$tool" >/dev/null || {
        echo "view-smoke: $tool is missing (apt-get install xvfb xdotool imagemagick)" >&2
        exit 1
    }
done
[ -x "$ivga" ] || cargo build --quiet --bin ivga
py=$(tools/setup/python.sh)

rm -rf "$out"
mkdir -p "$out"
start=$(date +%s.%N)
# winit and Mesa's window-system code want a runtime directory; a private
# one keeps them quiet.
XDG_RUNTIME_DIR=$(mktemp -d)
export XDG_RUNTIME_DIR

# Few paths a vertex: the probe colours and the indirect light need only be
# the same in the window and in `ivga render`, not converged.
"$ivga" -q light "$scene" -o "$out/lit" --samples 16
for light in both direct indirect; do
    "$ivga" -q render "$out/lit/scene.toml" --camera main --width $size --height $size \
        --light $light -o "$out/render-$light.png"
done

xvfb_pid=
view_pid=
cleanup() {
    [ -n "$view_pid" ] && kill "$view_pid" 2>/dev/null || true
    [ -n "$xvfb_pid" ] && kill "$xvfb_pid" 2>/dev/null || true
    rm -rf "$XDG_RUNTIME_DIR"
}
trap cleanup EXIT
Xvfb "$display" -screen 0 1024x768x24 -nolisten tcp >"$out/xvfb.log" 2>&1 &
xvfb_pid=$!
export DISPLAY=$display
for _ in $(seq 100); do
    xdotool getdisplaygeometry >/dev/null 2>&1 && break
    sleep 0.1
done

"$ivga" view "$out/lit/scene.toml" --camera main --width $size --height $size \
    >"$out/view.log" 2>&1 &
view_pid=$!
# The viewer prints "first frame after N ms" once it has presented one.
for _ in $(seq 600); do
    grep -q "first frame" "$out/view.log" && break
    kill -0 "$view_pid" 2>/dev/null || {
        echo "view-smoke: ivga view exited before its first frame:" >&2
        cat "$out/view.log" >&2
        exit 1
    }
    sleep 0.1
done
grep -q "first frame" "$out/view.log" || {
    echo "view-smoke: no frame within 60 s" >&2
    exit 1
}
window=$(xdotool search --sync --name '^ivga view' | head -1)
xdotool windowfocus --sync "$window"

# Each state gets two seconds: several frames even when the probe view
# makes lavapipe take a few hundred milliseconds a frame.
shot() {
    sleep 2
    import -window "$window" "$out/$1.png"
}
shot both
xdotool key 2
shot indirect
xdotool key 1
shot direct
xdotool key 3 p
shot probes
xdotool key p t
shot residency
xdotool key t h
shot help
xdotool key Escape
for _ in $(seq 100); do
    kill -0 "$view_pid" 2>/dev/null || break
    sleep 0.1
done
if kill -0 "$view_pid" 2>/dev/null; then
    echo "view-smoke: ivga view still running 10 s after Esc" >&2
    exit 1
fi
status=0
wait "$view_pid" || status=$?
view_pid=
[ "$status" -eq 0 ] || {
    echo "view-smoke: ivga view exited with $status after Esc:" >&2
    cat "$out/view.log" >&2
    exit 1
}

"$py" tools/dev/view_check.py "$out"
end=$(date +%s.%N)
echo "view-smoke: $(grep -o 'first frame after [0-9]* ms' "$out/view.log"), whole script $(awk "BEGIN { printf \"%.0f\", $end - $start }") s; pictures in $out"

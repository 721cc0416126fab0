#!/usr/bin/env bash
# `irlkit record` played through a real X display: Xvfb, real key events from xdotool (XTEST),
# then the saved files checked. The part of this that needs no X server runs in the test suite
# (tests/test_record.py, pygame events on SDL's dummy driver); this is the check a person's
# keyboard would make.
#
#   apt-get install -y xvfb xdotool      # Debian
#   scripts/record_xdotool.sh [OUTDIR]   # IRLKIT=.venv/bin/irlkit by default; DISPLAY :99
#
# Session 1 (MountainCar, --countdown 1, --max-steps 60, 3 episodes asked):
#   episode 1: Right pressed and held during the countdown and 1.5 s after it (must neither start
#   the episode nor count), released; Left starts it (its first action must be 0), held 1 s;
#   P, 2 s paused, P; Right held to the end (the pause must leave no run of no-ops);
#   its last state stays on screen for 1 s (min(1 s, the countdown)) before the next countdown;
#   episode 2: Right still held from episode 1 through the countdown and 1 s after it (must not
#   start it), Left pressed with Right still down (the first actions must be Left, not the
#   both-keys no-op), both released after 0.5 s: no-ops to the end;
#   episode 3: Left starts it, Backspace after 0.5 s (discarded); the next attempt starts on Left
#   and Esc ends it mid-episode. Expected: 2 episodes kept, 1 discarded, in the file's summary.
# Session 2 (MountainCar, default speed): the push-with-the-motion actions from the same seeded
#   start, each key held for its steps at 16 per second (keydown/keyup at absolute times): the
#   recording must reach the flag, with no warning and the next command printed.
# Session roll (MountainCar, --max-steps 48): Left held 1 s, Right pressed with Left still down
#   for 0.25 s (a person's roll-over), then back the same way: no step may be a no-op.
# Session 3 (Acrobot, --max-steps 20): started, then the focus moved to the root window for 4 s
#   (longer than the episode): nothing may be saved until the window has focus again and P is
#   pressed.
# Session 4 and 5 (Acrobot, --max-steps 20): one episode played to its end, the next started, then
#   the recorder is sent SIGTERM (4) or SIGKILL (5): the finished episode must be in the file.
# Screenshots of the window (pillow's ImageGrab): OUTDIR/{countdown,ready,paused,play,acrobot}.png
# and both tasks side by side in OUTDIR/window.png (docs/record_window.png).
set -euo pipefail

OUT=${1:-$(mktemp -d)}
IRLKIT=${IRLKIT:-.venv/bin/irlkit}
PY=${PY:-.venv/bin/python}
export DISPLAY=${DISPLAY_NUM:-:99}
unset SDL_VIDEODRIVER
mkdir -p "$OUT"
rm -f "$OUT"/*.npz

XVFB_PID=""
if ! xdotool getmouselocation >/dev/null 2>&1; then
    Xvfb "$DISPLAY" -screen 0 1024x768x24 -nolisten tcp >"$OUT/xvfb.log" 2>&1 &
    XVFB_PID=$!
    sleep 2
fi
cleanup() { if [ -n "$XVFB_PID" ]; then kill "$XVFB_PID" 2>/dev/null || true; fi; }
trap cleanup EXIT

window() {  # focus the window of process $1 (SDL's title is not found by search --name here)
    local wid
    wid=$(xdotool search --sync --pid "$1" | head -1)
    # without a window manager windowactivate is refused (_NET_ACTIVE_WINDOW): windowfocus
    xdotool windowactivate --sync "$wid" 2>/dev/null || xdotool windowfocus --sync "$wid"
    echo "window $wid of pid $1 focused"
}

shot() {  # screenshot of window $1 into $OUT/$2.png
    eval "$(xdotool getwindowgeometry --shell "$1")"
    "$PY" -c "from PIL import ImageGrab; ImageGrab.grab(bbox=($X, $Y, $X + $WIDTH, $Y + $HEIGHT), \
xdisplay='$DISPLAY').save('$OUT/$2.png')"
}

echo "== session 1: countdown, held keys, pause, discard, Esc ($OUT/play.npz)"
"$IRLKIT" record mountaincar --episodes 3 --countdown 1 --max-steps 60 --seed 0 \
    --out "$OUT/play.npz" >"$OUT/play.log" 2>&1 &
REC=$!
window "$REC"
WID=$(xdotool search --pid "$REC" | head -1)
xdotool keydown Right        # during the countdown
sleep 0.4
shot "$WID" countdown
sleep 2.1                    # 1 s countdown + 1.5 s of waiting with Right held
shot "$WID" ready
xdotool keyup Right
sleep 0.3
xdotool keydown Left         # starts episode 1
sleep 1
xdotool keyup Left key p     # pause
sleep 1
shot "$WID" paused
sleep 1
xdotool key p keydown Right  # resume; Right to the end (44 more steps at 16 fps: 2.75 s)
sleep 5.75                   # episode 1's last state (1 s), episode 2's countdown (1 s) and 1 s
                             # of waiting, Right still down
xdotool keydown Left         # starts episode 2 with Right still down
sleep 0.5
shot "$WID" play
xdotool keyup Left keyup Right
sleep 6                      # the rest of episode 2 (no keys), its last state (1 s) and
                             # episode 3's countdown
xdotool keydown Left         # starts episode 3
sleep 0.5
xdotool key BackSpace        # discarded
xdotool keyup Left
sleep 1.5
xdotool keydown Left         # a new attempt
sleep 0.5
xdotool keyup Left key Escape
wait "$REC" || true
cat "$OUT/play.log"

echo "== session flag: keys held on a schedule reach the flag ($OUT/flag.npz)"
"$IRLKIT" record mountaincar --episodes 1 --countdown 1 --seed 0 \
    --out "$OUT/flag.npz" >"$OUT/flag.log" 2>&1 &
REC=$!
window "$REC"
sleep 1.5
# the push-with-the-motion actions from the same seeded start, pressed at 16 steps per second
# (the default speed) at absolute times, as a person holding each key for that long would
"$PY" - <<'EOF'
import subprocess
import time

import gymnasium as gym

env = gym.make("MountainCar-v0")
obs, _ = env.reset(seed=0)
acts = []
while True:
    acts.append(2 if obs[1] >= 0 else 0)
    obs, _, term, trunc, _ = env.step(acts[-1])
    if term or trunc:
        break
key = {0: "Left", 2: "Right"}
t0, held = time.perf_counter(), None
for i, a in enumerate(acts):
    if key[a] != held:
        time.sleep(max(0.0, t0 + i / 16 - time.perf_counter()))
        cmd = (["keyup", held] if held else []) + ["keydown", key[a]]
        subprocess.run(["xdotool", *cmd], check=True)
        held = key[a]
time.sleep(max(0.0, t0 + len(acts) / 16 + 1 - time.perf_counter()))
subprocess.run(["xdotool", "keyup", held], check=True)
print(f"pressed the {len(acts)}-step schedule")
EOF
wait "$REC" || true
cat "$OUT/flag.log"

echo "== session roll: rolling from one arrow to the other ($OUT/roll.npz)"
"$IRLKIT" record mountaincar --episodes 1 --countdown 0.5 --max-steps 48 \
    --out "$OUT/roll.npz" >"$OUT/roll.log" 2>&1 &
REC=$!
window "$REC"
sleep 1.5
xdotool keydown Left         # starts; 16 steps of Left
sleep 1
xdotool keydown Right        # pressed before Left is lifted, as a person switches
sleep 0.25
xdotool keyup Left
sleep 1
xdotool keydown Left         # and back
sleep 0.25
xdotool keyup Right
sleep 1.5
xdotool keyup Left
wait "$REC" || true
cat "$OUT/roll.log"

echo "== session focus: the window losing focus pauses ($OUT/focus.npz)"
"$IRLKIT" record acrobot --episodes 1 --countdown 0.5 --max-steps 20 \
    --out "$OUT/focus.npz" >"$OUT/focus.log" 2>&1 &
REC=$!
window "$REC"
WID=$(xdotool search --pid "$REC" | head -1)
sleep 1.5
xdotool key space            # starts: 20 no-op steps at 8 fps would end it in 2.5 s
sleep 0.5
xdotool windowfocus "$(xdotool search --maxdepth 0 --name '' | head -1)"  # the root window
sleep 4
if [ -e "$OUT/focus.npz" ]; then echo saved >"$OUT/focus.unfocused"; else echo none >"$OUT/focus.unfocused"; fi
xdotool windowfocus --sync "$WID"
sleep 0.5
xdotool key p                # resumes
sleep 4
wait "$REC" || true
cat "$OUT/focus.log"

for sig in TERM KILL; do
    echo "== session SIG$sig: a finished episode survives ($OUT/sig$sig.npz)"
    "$IRLKIT" record acrobot --episodes 3 --countdown 0.5 --max-steps 20 \
        --out "$OUT/sig$sig.npz" >"$OUT/sig$sig.log" 2>&1 &
    REC=$!
    window "$REC"
    sleep 1
    xdotool key space        # episode 1: 20 no-op steps at 8 fps, 2.5 s
    sleep 4
    xdotool key space        # episode 2 starts
    sleep 1
    if [ "$sig" = TERM ]; then shot "$(xdotool search --pid "$REC" | head -1)" acrobot; fi
    kill -"$sig" "$REC"
    wait "$REC" || true
    cat "$OUT/sig$sig.log"
done

"$PY" - "$OUT" <<'EOF'
import sys
from pathlib import Path

import numpy as np

from irlkit.data import load_demonstrations

out = Path(sys.argv[1])
ok = True


def check(what: str, cond: bool) -> None:
    global ok
    ok &= bool(cond)
    print(f"{'ok  ' if cond else 'FAIL'} {what}")


demos = load_demonstrations(out / "play.npz")
acts = [t.actions.tolist() for t in demos]
print("session 1 actions (L left, . none, R right):")
for ep in acts:
    print("  ", "".join("L.R"[a] for a in ep))
print("session 1 summary:", demos.metadata["summary"])
check("two episodes kept (the discarded one and the one Esc ended are not)", len(acts) == 2)
a = np.array(acts[0])
check("episode 1 starts on Left, not on the Right held through the countdown", a[0] == 0)
check("60 steps, ended by the time limit", len(a) == 60 and demos.trajectories[0].truncated)
change = np.flatnonzero(np.diff(a) != 0) + 1
runs = [(int(a[i]), int(j - i)) for i, j in zip(np.r_[0, change], np.r_[change, len(a)])]
noop_runs = [n for v, n in runs if v == 1]
check(f"the 2 s pause left no run of no-ops (no-op runs: {noop_runs})", max(noop_runs, default=0) <= 3)
check("Left ~1 s (16 fps), then Right", 10 <= int((a == 0).sum()) <= 22 and a[-1] == 2)
b = np.array(acts[1])
check("episode 2 starts on Left although Right was still held", b[0] == 0 and b[1] == 0)
check("episode 2: Left ~0.5 s, then no key", 5 <= int((b == 0).sum()) <= 12 and b[-1] == 1)
summary = demos.metadata["summary"]
check("summary: 2 episodes, 120 steps, 1 discarded",
      summary == {"episodes": 2, "steps": 120, "successes": 0, "discarded": 1})
log = (out / "play.log").read_text()
check("the discard and the summary are printed",
      "discarded after" in log and "summary: kept 2 episode(s), 120 steps" in log)
flag = load_demonstrations(out / "flag.npz")
log = (out / "flag.log").read_text()
check(f"the scheduled play reached the flag in {len(flag.trajectories[0])} steps, no warning",
      flag.trajectories[0].terminated and flag.metadata["summary"]["successes"] == 1
      and "warning" not in log and "next: irlkit run mountaincar --demos" in log)
roll = load_demonstrations(out / "roll.npz").trajectories[0].actions
print("session roll actions:", "".join("L.R"[a] for a in roll))
check("a 0.25 s roll-over between the arrows records the new arrow at once, no no-op",
      int((roll == 1).sum()) == 0 and roll[0] == 0 and 2 in roll and roll[-1] == 0)
unfocused = (out / "focus.unfocused").read_text().strip()
focus = [len(t) for t in load_demonstrations(out / "focus.npz")]
check(f"unfocused for 4 s, nothing played (file {unfocused}); after P, {focus} steps",
      unfocused == "none" and focus == [20])
for sig in ("TERM", "KILL"):
    d = load_demonstrations(out / f"sig{sig}.npz")
    check(f"SIG{sig}: the finished episode is kept ({[len(t) for t in d]} steps)",
          [len(t) for t in d] == [20])
from PIL import Image  # noqa: E402

left, right = Image.open(out / "countdown.png"), Image.open(out / "acrobot.png")
both = Image.new("RGB", (left.width + right.width + 10, max(left.height, right.height)), "white")
both.paste(left, (0, 0))
both.paste(right, (left.width + 10, 0))
both.save(out / "window.png")
print(f"screenshots in {out}: countdown, ready, paused, play, acrobot, window (the first and last)")
sys.exit(0 if ok else 1)
EOF

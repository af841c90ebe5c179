#!/bin/sh
# Makes docs/img/planned_move.png and docs/img/planned_move.gif, the README's planned motion:
# the paper's arm from q0 = (-0.1, 0.1, 0.1) to the end-point (3.5, 3.0) past two circles of
# radius 0.3 b (the follow-up paper's kind of scene), clearance 0.02 b, planner lattice; the
# figure shows the arm at several waypoints and the clearance along the swept motion, the
# animation every planned waypoint with the obstacles.
# Run from the repository root with the extra plot installed: pip install -e ".[plot]"
set -eu
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
scene="--obstacle circle 5.2 2.3 0.3 --obstacle circle 2.6 3.9 0.3"
# shellcheck disable=SC2086
dualtriangle plan 3.5 3.0 --q0 -0.1 0.1 0.1 $scene --clearance 0.02 --out "$tmp/plan.csv" \
    --figure docs/img/planned_move.png --no-progress
# shellcheck disable=SC2086
dualtriangle animate --from "$tmp/plan.csv" --out docs/img/planned_move.gif $scene --fps 5 \
    --dpi 60 --no-progress

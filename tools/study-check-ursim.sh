#!/usr/bin/env bash
# The study pipeline checked on convey-ursim (docs/src/study-session.md): PER
# participants per condition (default 3; the paper's models adapter, mimic and
# explorer-ucb in turn, a seed each) live through convey-ursim, the executor's RTDE
# backend, the planner and a model station, then each again in-process with the same
# model, seed and planner configuration, then `convey-study compare`. REACHES=1
# shortens the sessions. Needs the programs built (cargo build --workspace --bins).
set -u
cd "$(dirname "$0")/.."
B=${BIN:-target/debug}
PER=${PER:-3}; REACHES=${REACHES:-}
ID=ursim-eq-$$; P1=$((20000 + RANDOM % 5000)); P2=$((P1 + 1)); HOST=127.0.0.2
COMMON="--robot-id $ID --no-multicast --cfg transport/link/tx/lease:1000"
CLIENT="$COMMON --connect tcp/127.0.0.1:$P1 --connect tcp/127.0.0.1:$P2"
if [ -n "${OUT:-}" ] && [ -e "$OUT" ]; then echo "OUT=$OUT exists: give a new directory" >&2; exit 2; fi
OUT=${OUT:-$(mktemp -d /tmp/convey-ursim-check.XXXXXX)}; mkdir -p $OUT/live $OUT/reference
echo "writing into $OUT"
echo 'arm = "ur10"' > $OUT/arm.toml
$B/convey-ursim --arm ur10 --host $HOST > $OUT/ursim.log 2>&1 & URSIM=$!
sleep 2
$B/convey-planner run $COMMON --listen tcp/127.0.0.1:$P1 --scene deploy/scenes/paper.toml > $OUT/planner.log 2>&1 & PLANNER=$!
sleep 2
$B/convey-robot run $COMMON --listen tcp/127.0.0.1:$P2 --connect tcp/127.0.0.1:$P1 --backend rtde --controller $HOST --config $OUT/arm.toml > $OUT/robot.log 2>&1 & ROBOT=$!
sleep 4
MODELS=(adapter mimic explorer-ucb)
CONDS=(no_assist written ours)
R=(); [ -n "$REACHES" ] && R=(--reaches $REACHES)
start=$(date +%s)
for c in 0 1 2; do for i in $(seq 0 $((PER-1))); do
  m=${MODELS[$((i % 3))]}; seed=$((7000 + 10*c + i)); p=U$c$i
  $B/convey-operator run $CLIENT --input model:$m --seed $seed > $OUT/station-$p.log 2>&1 &
  S=$!
  $B/convey-study session $CLIENT --study-dir $OUT/live/c$c --participant $p --condition ${CONDS[$c]} "${R[@]}" --reach-timeout 15 > $OUT/session-$p.log 2>&1 || echo "session $p failed"
  wait $S
  echo "$p live done at $(( $(date +%s) - start )) s"
done; done
for c in 0 1 2; do for i in $(seq 0 $((PER-1))); do
  m=${MODELS[$((i % 3))]}; seed=$((7000 + 10*c + i)); p=U$c$i
  $B/convey-study session --in-process $m --seed $seed --planner-config $OUT/live/c$c/$p/session.json --study-dir $OUT/reference/c$c --participant $p --condition ${CONDS[$c]} "${R[@]}" --reach-timeout 15 > $OUT/ref-$p.log 2>&1 || echo "ref $p failed"
done; done
kill $ROBOT $PLANNER $URSIM 2>/dev/null; wait 2>/dev/null
mkdir -p $OUT/live-all $OUT/reference-all
for c in 0 1 2; do mv $OUT/live/c$c/* $OUT/live-all/; mv $OUT/reference/c$c/* $OUT/reference-all/; done
$B/convey-study compare $OUT/live-all $OUT/reference-all; echo compare rc=$?
head -12 $OUT/live-all/comparison.md

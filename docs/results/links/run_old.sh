#!/bin/bash
# Plan every seed-12 scene with link collisions off (today's behaviour), verify with the default cell (links on).
B=/work/main/target/release/bomp
S=/work/scratch/s12/scn12h
mkdir -p old
for f in $S/scene_*[0-9].json; do
  n=$(basename $f .json)
  $B plan --scene $f --workcell nolinks.toml --out old/$n.traj.json -q > old/$n.plan.txt 2>&1 || { echo "$n plan-failed"; continue; }
  if [ -f old/$n.traj.json ]; then
    $B verify --scene $f --trajectory old/$n.traj.json --json -q > old/$n.verify.json 2>&1
    python3 -c "
import json,sys
r=json.load(open('old/$n.verify.json'))
c={x['name']:x for x in r['checks']}
print('$n', 'exact', c['exact geometry']['passed'], 'links', c['links']['passed'], round(c['links']['value'],4), c['links']['detail'][:0])
"
  fi
done

#!/usr/bin/env bash
# The worked example's co-design over the identified distribution, in two stages (about 7 min
# on two cores): the shaper, Q, R and the friction compensation's gain first, then the gated
# integral action added and everything tuned again from there. Each stage's batch is 16 draws
# from docs/identify/identified.json with the cart's Coulomb force spread by ±50 %.
set -euo pipefail
cd "$(dirname "$0")/../.."
RIG=(--set 'plant.joint_stiffness=[5.600063076839657, 440.0164331157136]'
     --set 'plant.joint_damping=[0.01000974177572593, 0.005963449891928811]'
     --set plant.cart_friction=0.3012392475867781 --set plant.cart_coulomb=0.19997077147854064
     --set controller.viscous=0.3012392475867781 --set controller.coulomb=0.19997077147854064
     --set controller.coulomb_velocity=0.01)
# (the controller's belief of the friction written into the design: a run with the rig's friction
# changed by --set keeps the identified belief, as a sweep's drawn plants do)
ROBUST=(--set tuning.steps=400 --set 'tuning.robust.mode="worst"' --set tuning.robust.samples=16
        --set 'tuning.robust.distribution="identified"' --set 'tuning.robust.identified="docs/identify/identified.json"'
        --set tuning.robust.coulomb_error=0.5 --set tuning.weight_tail=1.0 --set tuning.learning_rate=0.02
        --set tuning.shaper.impulses=9 --set tuning.shaper.max_duration=2.5)
# stage 1: from the paper plant's co-design (docs/tune/codesign.toml) on the identified plant
jflex tune --config docs/tune/codesign.toml "${RIG[@]}" "${ROBUST[@]}" \
  --set 'tuning.tune=["Q", "R", "shaper", "compensation"]' --set 'controller.friction_compensation="estimate"' \
  --no-progress --json docs/identify/codesign_stage1.json --write-config docs/identify/codesign_stage1.toml \
  --plot docs/identify/codesign_stage1.png
# stage 2: integral action gated to 5 mm, from stage 1's design and shaper
jflex tune --config docs/identify/codesign_stage1.toml "${ROBUST[@]}" \
  --set 'tuning.tune=["Q", "R", "shaper", "integral", "compensation"]' --set lqr.integral=30 \
  --set lqr.integral_band=0.005 --set 'tuning.shaper.init="config"' \
  --no-progress --json docs/identify/codesign.json --write-config docs/identify/codesign.toml \
  --plot docs/identify/codesign.png

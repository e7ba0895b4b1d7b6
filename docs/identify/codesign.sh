#!/usr/bin/env bash
# The worked example's co-design over the identified distribution, in four stages (about 11 min
# on two cores): the shaper, Q, R and the friction compensation's gain first, then the gated
# integral action added and everything tuned again from there; the batch of these two is 16
# draws from docs/identify/identified.json with the cart's Coulomb force spread by ±50 %. Then
# twice more over the rig's ±2 % stiffness box (16 draws and its 16 corners) with the Coulomb
# force spread by ±55 %, at a learning rate of 0.01 and of 0.005: the identified draws spread
# the stiffnesses by 0.2 %, and a shaper tuned that narrowly rang on at +50 % friction.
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
  --no-progress --json docs/identify/codesign_stage2.json --write-config docs/identify/codesign_stage2.toml \
  --plot docs/identify/codesign_stage2.png
# stages 3 and 4: the same keys over the ±2 % stiffness box and its corners, Coulomb ±55 %
BOX=(--set tuning.steps=300 --set 'tuning.robust.distribution="box"' --set tuning.robust.stiffness_error=0.02
     --set tuning.robust.mass_error=0.0 --set tuning.robust.vertices=true --set tuning.robust.coulomb_error=0.55
     --set 'tuning.shaper.init="config"')
jflex tune --config docs/identify/codesign_stage2.toml "${BOX[@]}" --set tuning.learning_rate=0.01 \
  --no-progress --json docs/identify/codesign_stage3.json --write-config docs/identify/codesign_stage3.toml \
  --plot docs/identify/codesign_stage3.png
jflex tune --config docs/identify/codesign_stage3.toml "${BOX[@]}" --set tuning.learning_rate=0.005 \
  --no-progress --json docs/identify/codesign.json --write-config docs/identify/codesign.toml \
  --plot docs/identify/codesign.png

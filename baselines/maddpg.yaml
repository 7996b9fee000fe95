# Vanilla MADDPG: the same learner and hyper-parameters as DMADDPG on the env with the
# leader switch off: mean command plus disturbance (DESIGN §1; registry entry `maddpg`).
# Every profile is dmaddpg's: each block extends the block of the same name in
# baselines/dmaddpg.yaml (`extends: dmaddpg:P`, the format in that file's header)
# and changes nothing. The switch is not a key here: the registry entry fixes
# `leader_switch: false` (MethodSpec.sim_overrides), applied after the profile's
# `sim` block. A key added to a block here would change maddpg's profile alone.
# (`assembled` and `assembled_release` were `apart` and `release`, still aliases.)

smoke:            # seconds: checks the plumbing, not learning
  extends: dmaddpg:smoke

quick:            # as dmaddpg's quick: about 6 minutes per run on one core
  extends: dmaddpg:quick

paper:            # dmaddpg's paper block: Table I, §III.B.3, §IV.B
  extends: dmaddpg:paper

levers:
  extends: dmaddpg:levers

split:            # about 60 minutes on 2 cores, as dmaddpg's split
  extends: dmaddpg:split

split_dr:
  extends: dmaddpg:split_dr

assembled:
  extends: dmaddpg:assembled

assembled_release:
  extends: dmaddpg:assembled_release

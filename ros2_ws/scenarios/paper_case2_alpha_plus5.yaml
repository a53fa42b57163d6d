# Paper case 2 (docs/model.md section 9): plant alpha +5 % (controllers keep the nominal alpha): I&I vs backstepping
# Lockstep at 10 kHz with the paper's gains: the paper's laws are continuous-time, and at 10 kHz
# with an exact hold (no extra delay) the offline simulator is within 1.3 % of its 20 kHz results
# on peak and rms body acceleration and peak travel for every case and law (docs/nodes.md, "Rate
# of the paper cases"); at 5 kHz adaptive I&I is 17 % off, at 2 kHz backstepping chatters on the
# spool stop, at 1 kHz I&I leaves its manifold (p Ts < 1 needs > 1.2 kHz).
rig:
  description: "plant alpha +5 % (controllers keep the nominal alpha): I&I vs backstepping"
  paper_case: 2
  controllers: [ii, backstepping]
/**:
  ros__parameters:
    rate_hz: 10000.0
    duration: 3.0
road_node:
  ros__parameters:
    profile: bump        # r = a (1 - cos 8 pi t) on 0.5..0.75 s
    bump:
      amplitude: 0.04    # [m] peak height 2a = 8 cm
      start: 0.5         # [s]
      duration: 0.25     # [s]
plant_node:
  ros__parameters:
    mode: lockstep
    substeps: 2          # RK4 step 50 us, as the 20 kHz reference
    alpha_scale: 1.05
controller_node:
  ros__parameters:
    controller: ii
    gain_set: paper
    theta_hat_scale: 1.0

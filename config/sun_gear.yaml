# The sun gear into a planetary set (thesis 4.4): adept_sim builds the carrier and its
# planets, the supervisor hunts in yaw. Pass with: bringup --params-file config/sun_gear.yaml;
# the trial seed is `seed` (e.g. in a `/**:` section).
adept_sim:
  ros__parameters:
    task: sun_gear
    sun_gear.confining_ring: true       # false: the planets turn freely (table 4.3)
assembly_supervisor:
  ros__parameters:
    sun_gear.strategy: auto             # hunting with the ring, trivial without it
    sun_gear.controller: nac            # or ifc, nac_original
    sun_gear.jam_recovery: false        # true: back off, lift and resume on a jam
    sun_gear.flange_torque_limit_nm: 1.0

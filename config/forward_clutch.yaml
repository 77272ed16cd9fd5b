# The forward clutch (thesis 4.3): adept_sim builds the housing and its five floating rings,
# the supervisor runs the blind 3-D search. Pass with: bringup --params-file
# config/forward_clutch.yaml; the trial seed is `seed` (e.g. in a `/**:` section).
adept_sim:
  ros__parameters:
    task: forward_clutch
    forward_clutch.worn: false          # true: the worn clutch of table 4.1
assembly_supervisor:
  ros__parameters:
    forward_clutch.strategy: improved   # or basic (before thesis 4.3.3)
    forward_clutch.controller: nac      # or ifc, nac_original
    forward_clutch.rcc: compliant       # or locked

# The multi-tier peg-in-hole assembly (thesis 5.1-5.5): adept_sim builds the fixture, the
# supervisor runs the thesis' automaton. Pass with: bringup --params-file config/peg_in_hole.yaml
# The trial seed (task drawing, sensor noise) is `seed`, e.g. in a `/**:` section.
adept_sim:
  ros__parameters:
    task: peg_in_hole
    peg_in_hole.layers: 6
    # peg_in_hole.hole_diameters: [0.058]   # one for all layers or one per layer; unset: drawn
assembly_supervisor:
  ros__parameters:
    peg_in_hole.strategy: thesis      # or improved (known centre, spiral search)

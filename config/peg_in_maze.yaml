# The peg-in-maze (thesis 5.6): adept_sim builds the keyed peg and the six C/SS/DS layers,
# the supervisor searches, identifies layers when it must, backtracks and gives up. Pass with:
# bringup --params-file config/peg_in_maze.yaml (demo --task peg_in_maze does); the trial
# seed is `seed` (e.g. in a `/**:` section).
adept_sim:
  ros__parameters:
    task: peg_in_maze
    # Top to bottom; +/-: the SS slot toward +x/-x; '' draws one of the 48 from the seed.
    # The thesis' case that needs backtracking:
    peg_in_maze.configuration: 'C,SS+,C,DS,SS-,C'
assembly_supervisor:
  ros__parameters:
    peg_in_maze.controller: nac

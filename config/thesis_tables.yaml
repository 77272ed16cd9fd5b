# The thesis' result tables as campaigns (`campaign thesis NAME`): per table the
# assembly, what is held fixed (`set`), and its rows with the thesis' trial count
# (`n`) and figures. A table whose assembly is not registered yet is listed as
# unavailable.
table4.1:
  task: forward_clutch
  about: 'worn clutch, RCC locked: the basic strategy against the improved one (thesis 4.3.4)'
  set:
    worn: true
    rcc: locked
    controller: nac
  rows:
  - label: basic
    values:
      strategy: basic
    thesis:
      n: 32
      mean_s: 9.56
      sd_s: 4.49
  - label: improved
    values:
      strategy: improved
    thesis:
      n: 23
      mean_s: 2.5
      sd_s: 1.01
table4.2:
  task: forward_clutch
  about: 'new clutch, improved strategy: IFC and NAC, RCC compliant and locked (thesis 4.3.4)'
  set:
    worn: false
    strategy: improved
  rows:
  - label: IFC, RCC compliant
    values:
      controller: ifc
      rcc: compliant
    thesis:
      n: 30
      mean_s: 5.0
      sd_s: 0.88
  - label: NAC, RCC locked
    values:
      controller: nac
      rcc: locked
    thesis:
      n: 30
      mean_s: 4.1
      sd_s: 0.99
  - label: NAC, RCC compliant
    values:
      controller: nac
      rcc: compliant
    thesis:
      n: 30
      mean_s: 3.6
      sd_s: 0.78
table4.3:
  task: sun_gear
  about: sun gear without the confining ring, RCC compliant (thesis 4.4.3)
  set:
    confining_ring: false
    rcc: compliant
  rows:
  - label: NAC
    values:
      controller: nac
    thesis:
      n: 30
      mean_s: 4.84
      sd_s: 0.88
  - label: IFC
    values:
      controller: ifc
    thesis:
      n: 30
      mean_s: 5.03
      sd_s: 0.85
table4.4:
  task: sun_gear
  about: sun gear with the confining ring (thesis 4.4.3)
  set:
    confining_ring: true
  rows:
  - label: NAC
    values:
      controller: nac
    thesis:
      n: 30
      successes: 30/30
      mean_s: 10.9
      sd_s: 10.9
  - label: IFC
    values:
      controller: ifc
    thesis:
      n: 30
      successes: 15/30
peg_in_hole_5.5:
  task: peg_in_hole
  about: six-layer peg-in-hole (thesis 5.5.4); the thesis ran it under stiffness control (ifc)
  set:
    layers: 6
  rows:
  - label: thesis strategy, ifc
    values:
      strategy: thesis
      controller: ifc
    thesis:
      n: 10
      mean_s: 140.0
  - label: thesis strategy, nac
    values:
      strategy: thesis
      controller: nac
    thesis:
      n: 10
      text: '-'
  - label: improved strategy, nac
    values:
      strategy: improved
      controller: nac
    thesis:
      n: 10
      text: '-'
peg_in_hole_corner:
  task: peg_in_hole
  about: the corner case (layer 2 in a corner, its hole at maximum eccentricity; thesis 5.5.4, ~20 s to find it)
  set:
    layers: 6
    case: corner
  rows:
  - label: thesis strategy, ifc
    values:
      strategy: thesis
      controller: ifc
    thesis:
      n: 10
      text: ~20 s to find the corner hole
  - label: thesis strategy, nac
    values:
      strategy: thesis
      controller: nac
    thesis:
      n: 10
      text: '-'

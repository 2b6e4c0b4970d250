# The transfer chute of protocols/transfer-chute.yaml with ore-to-steel adhesion at 0.1 of the
# card's k_adh (walls.adhesion_fraction; 0 is the base scene, 1.0 the adhesive-liners scene):
# between the two measured ends, where does build-up begin? (issue 7)
based_on: ../../../protocols/transfer-chute.yaml
name: belt-to-belt transfer chute, ore-to-steel adhesion 0.1
walls:
  adhesion_fraction: 0.1

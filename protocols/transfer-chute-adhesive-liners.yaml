# The transfer chute of transfer-chute.yaml with ore that sticks to the steel plates and belts
# as it sticks to itself: k_adh of ore on steel = the card's k_adh (adhesion_fraction 1.0).
# Wet fines smear liners in practice; the seed measures no ore-to-steel adhesion, so the
# fraction is an open choice, named here. With 0 (the base scene) nothing can build up on a
# plate but by friction and the weight of the ore above it.
based_on: transfer-chute.yaml
name: belt-to-belt transfer chute, adhesive liners
walls:
  adhesion_fraction: 1.0

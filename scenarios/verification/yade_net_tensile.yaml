# The net of YADE's tensile test example (examples/WireMatPM/wiretensiltest.py, Thoeni et al. 2013):
# a double-twisted hexagonal mesh, twists 0.08 m apart (D) with a mesh height of 0.16 m and 0.04 m
# twists, 2.7 mm wire, a 3.4 mm straight edge wire down each side, and WirePM's double-twist model
# (type 0, lambda_eps 0.4, lambda_k 0.66, Poisson ratio 0.3). Pulled along the twists,
#   tdem mesh-test scenarios/verification/yade_net_tensile.yaml --width 0.96 --length 0.52 --direction along
# gives the panel YADE's example pulls (0.96 m x 0.52 m, 178 nodes, 239 links); its curve is compared
# with YADE's (tests/data/yade_net_tensile.csv, made by benchmarks/yade_net_tensile.py) in
# tests/test_yade_net_tensile.py. The slope below only hosts the mesh; mesh-test pulls a flat panel.
scenario: yade-net-tensile
duration: 1.0
slope:
  generate: {kind: highwall, height: 4, face_angle_deg: 72, width: 3, crest_length: 2, toe_length: 2, facet_size: 1.0}
drapery:
  pattern: hexagonal
  opening: 0.08                  # m, D: distance between neighbouring twists of a row
  mesh_height: 0.16              # m, H
  twist_length: 0.04             # m
  wire:
    diameter: 2.7e-3             # m
    curve_units: stress          # Pa
    curve: [[0.0019230769, 2.5e8], [0.0192, 3.2195e8], [0.05, 3.8292e8], [0.15, 5.1219e8],
            [0.25, 5.5854e8], [0.3, 5.6585e8], [0.35, 5.6585e8]]
  selvedge: {diameter: 3.4e-3}   # the example's edge wire, of the same steel's curve
  wire_model: {type: double_twist, lambda_eps: 0.4, lambda_k: 0.66, poisson: 0.3}
  node_radius: 0.0108            # m, 4 wire diameters as the example's
  cover: {width: 1.0}

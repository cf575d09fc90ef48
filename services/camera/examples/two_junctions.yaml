# A hand-written floor: an entrance corridor, a T junction and an X junction.
# Load it with `camera.building_file: services/camera/examples/two_junctions.yaml`
# or `iros sim export --building services/camera/examples/two_junctions.yaml --out runs/two`.
name: two_junctions
corridor_width: 2.0
wall_height: 2.6
nodes:
  S: [0, 0]      # entrance (exit door on its end wall)
  T: [12, 0]     # T junction
  X: [12, 12]    # X junction
  W: [2, 12]
  E: [22, 12]
  N: [12, 22]
  D: [22, 0]
corridors:
  - [S, T]
  - [T, D]
  - [T, X]
  - {from: X, to: W, glass: true}
  - [X, E]
  - [X, N]
rooms:
  - {label: "A301", corridor: [S, T], at: 4.0, side: left}
  - {label: "A302", corridor: [S, T], at: 7.0, side: right}
  - {label: "A303", corridor: [T, D], at: 5.0, side: left}
  - {label: "A304", corridor: [T, X], at: 6.0, side: right}
  - {label: "A305", corridor: [X, W], at: 5.0, side: left}
  - {label: "A306", corridor: [X, E], at: 5.0, side: right}
  - {label: "A307", corridor: [X, N], at: 6.0, side: left}
posters:
  - {corridor: [T, X], at: 6.0, side: left, text: SEMINAR}
start: {node: S, towards: T}
exit: S
style:
  wall_texture: panels
  noise_sigma: 2.0

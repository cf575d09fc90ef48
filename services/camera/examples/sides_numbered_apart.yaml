# Failure class 3 (a choice that failed, repeated): the junction's board sends 102 left, and
# the left arm numbers each side on its own: 103 and 104 on the right come first, 102 on the
# left stands beyond them. One side's plates running away from the goal are no reason to turn
# back into the junction the board sent the robot from (the trip memory's entered-by note).
name: sides_numbered_apart
nodes: {S: [0, 0], J: [8, 0], N: [8, 14], E: [20, 0]}
corridors: [[S, J], [J, N], [J, E]]
rooms:
  - {label: "101", corridor: [S, J], at: 3.0, side: left}
  - {label: "102", corridor: [J, N], at: 9.0, side: left}
  - {label: "103", corridor: [J, N], at: 3.7, side: right}
  - {label: "104", corridor: [J, N], at: 7.5, side: right}
  - {label: "105", corridor: [J, E], at: 3.0, side: left}
  - {label: "106", corridor: [J, E], at: 5.5, side: right}
  - {label: "107", corridor: [J, E], at: 8.0, side: left}
start: {node: S, towards: J}
exit: S

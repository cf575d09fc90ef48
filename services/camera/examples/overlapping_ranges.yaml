# Failure class 1 (a sign read without its arrow), in the form unseen floors show most: two
# lines of the board before the junction both span the goal's number ('103-120 <-' and
# '106-110' with a drawn up-arrow for 108). OCR reads the up-arrow as '1', 'T' or nothing;
# without it only the wide left line has a direction and the robot turns into the wrong arm.
# Read from its pixels (perception.read_drawn_arrows), the narrower line ahead wins.
name: overlapping_ranges
nodes: {S: [0, 0], J: [8, 0], N: [8, 11], E: [22, 0]}
corridors: [[S, J], [J, N], [J, E]]
rooms:
  - {label: "101", corridor: [S, J], at: 2.5, side: left}
  - {label: "102", corridor: [S, J], at: 5.0, side: right}
  - {label: "103", corridor: [J, N], at: 3.0, side: right}
  - {label: "104", corridor: [J, N], at: 6.0, side: right}
  - {label: "120", corridor: [J, N], at: 8.5, side: left}
  - {label: "106", corridor: [J, E], at: 3.0, side: left}
  - {label: "107", corridor: [J, E], at: 5.5, side: right}
  - {label: "108", corridor: [J, E], at: 8.5, side: left}
  - {label: "110", corridor: [J, E], at: 11.0, side: right}
start: {node: S, towards: J}
exit: S

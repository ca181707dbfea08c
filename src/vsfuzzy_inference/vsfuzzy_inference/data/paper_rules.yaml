# The fuzzy knowledge base of the paper (§2.2, §3, Fig. 2, Table 2).
#
# Sets are triangles [centre, half_width]; the first and last set of a variable are shoulders
# (membership 1 beyond their centre).  Inputs arrive already scaled to [-1, 1] (Table 1).
variables:
  E:  {NL: [-1.0, 0.5], NS: [-0.5, 0.5], ZO: [0.0, 0.5], PS: [0.5, 0.5], PL: [1.0, 0.5]}
  DE: {NL: [-1.0, 0.5], NS: [-0.5, 0.5], ZO: [0.0, 0.5], PS: [0.5, 0.5], PL: [1.0, 0.5]}
  SE: {N: [-1.0, 1.0], Z: [0.0, 1.0], P: [1.0, 1.0]}
  U:  {NL: [-1.0, 0.5], NS: [-0.5, 0.5], ZO: [0.0, 0.5], PS: [0.5, 0.5], PL: [1.0, 0.5]}

output: U

# Table 2: rows are E, columns are DE.  With three inputs every cell also reads "and SE is Z".
table:
  row: E
  column: DE
  columns: [NL, NS, ZO, PS, PL]
  rows:
    NL: [NL, NL, NL, NS, ZO]
    NS: [NL, NL, NS, ZO, PS]
    ZO: [NL, NS, ZO, PS, PL]
    PS: [NS, ZO, PS, PL, PL]
    PL: [ZO, PS, PL, PL, PL]
  steady_state: {variable: SE, label: Z}

# The two steady-state rules below Table 2.
rules:
  - {if: {E: ZO, DE: ZO, SE: P}, then: PS}
  - {if: {E: ZO, DE: ZO, SE: N}, then: NS}

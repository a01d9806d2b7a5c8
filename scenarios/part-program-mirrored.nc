%
(the twin's sample part program, part-program.nc, mirrored in x: the same plate and bore)
(with its square corner on the left, reached moving -x; the arcs and the bore turn the other way)
(a path the fusion was not tuned on: scripts/fusion_variants.py runs it)
N10 G21 G90 G17 G64
N20 G0 X0 Y-6                 (lead-in: to the middle of the bottom edge)
N30 G1 X-10 Y-6 F240          (bottom edge to the square corner)
N40 G1 X-10 Y3                (left edge)
N50 G2 X-7 Y6 I3 J0           (top left corner, R3)
N60 G1 X7 Y6                  (top edge)
N70 G2 X10 Y3 I0 J-3          (top right corner)
N80 G1 X10 Y-3                (right edge)
N90 G2 X7 Y-6 I-3 J0          (bottom right corner)
N100 G1 X0 Y-6                (back to the lead-in point)
N110 G0 X-3 Y0                (to the bore)
N120 G4 P0.5                  (dwell: let the axes settle)
N130 G3 X-3 Y0 I3 J0 F180     (the bore, a full circle anticlockwise)
N140 G0 X0 Y0
N150 M30
%

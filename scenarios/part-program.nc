%
(twin sample part program: the outline of a 20 x 12 mm plate and a 6 mm bore)
(mm, absolute, XY plane; program zero = the display centre, trajectory.center_mm)
(three rounded corners of 3 mm radius and one square corner, contoured anticlockwise)
(at 240 mm/min; the bore clockwise at 180 mm/min.  No Z: this table has none.)
N10 G21 G90 G17 G64
N20 G0 X0 Y-6                 (lead-in: to the middle of the bottom edge)
N30 G1 X10 Y-6 F240           (bottom edge to the square corner)
N40 G1 X10 Y3                 (right edge)
N50 G3 X7 Y6 I-3 J0           (top right corner, R3)
N60 G1 X-7 Y6                 (top edge)
N70 G3 X-10 Y3 I0 J-3         (top left corner)
N80 G1 X-10 Y-3               (left edge)
N90 G3 X-7 Y-6 I3 J0          (bottom left corner)
N100 G1 X0 Y-6                (back to the lead-in point)
N110 G0 X3 Y0                 (to the bore)
N120 G4 P0.5                  (dwell: let the axes settle)
N130 G2 X3 Y0 I-3 J0 F180     (the bore, a full circle clockwise)
N140 G0 X0 Y0
N150 M30
%

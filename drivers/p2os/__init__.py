"""Pioneer 2 robots running P2OS: the pure protocol (:mod:`.protocol`), robot parameters
(:mod:`.params`), SI conversions (:mod:`.kinematics`), the ``p2os`` driver providing
``position2d`` (:mod:`.driver`) and a fake robot that speaks the same bytes (:mod:`.fake`)."""

"""Controller synthesis: Riccati equations and LQR (`_lqr`, `_dlqr`), pole placement (`_place`),
the reduced-order observer (`_observer`), the design and its closed-loop modes (`_design`), the
digital controller and its design for its rate (`_sampling`, `_discrete_design`), and stability
margins (`_margins`, `_loop_margins`)."""

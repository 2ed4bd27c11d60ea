"""Slip-control tour: the circle is held below the traction limit and lost above it."""

LESSON = "slip-control"
TITLE = "Lose the circle: the traction limit of the three-omni-wheel robot"


def run(demo):
    demo.reset()
    demo.set(controller="model-based", trajectory="circle", speed=1.2, mu_peak=0.8)
    demo.caption(
        "Model-based controller, 2 m circle at 1.2 m/s on μ_peak 0.8: the robot and the grey "
        "ghost (ideal rolling) coincide."
    )
    demo.play(4.0)
    demo.wait_next("Now the surface becomes ice-like: μ_peak 0.08 (v_max 0.89 m/s).")
    demo.action("mu_0_08")
    demo.caption("v²/R = 0.72 m/s² > a_max = 0.39 m/s²: the wheels turn red, spin, and slide off.")
    demo.play(5.0)
    demo.wait_next("Find the limit: just below v_max the circle is held again.")
    demo.action("below_limit")
    demo.caption("0.95 v_max on μ_peak 0.08: held within millimetres.")
    demo.play(5.0)
    demo.wait_next("Just above it...")
    demo.action("above_limit")
    demo.caption("1.05 v_max: the wheels pass the peak slip and the circle is lost.")
    demo.play(6.0)
    demo.wait_next("Slide 22's straight line with the PID.")
    demo.action("paper_line")
    demo.caption(
        "PID on the line: x_d ramps at 0.1 m/s to 4 m and stops; the largest lag, 0.65 m, "
        "comes after the stop (the lecture: about half a metre)."
    )
    demo.play(52.0)
    demo.pause()

"""Section 5.2 of the thesis: backstepping control (five steps, voltage level).

Run:  python analysis/section_5_2_backstepping.py [--quick]

The law of eqs 4.12-4.40 is derived from the symbolic model (virtual-control
derivatives by automatic differentiation) and driven at the motor-voltage
level, with the DC-motor dynamics of eq 3.24 as the fifth step.  The study's
section 5.2 (:func:`quadctl.thesis.study.section_backstepping`) ranks the
readings of the law and of the scenario, then runs Table 5.10's gains (with
the chosen reading's A5 and motor supply) and quadctl's APSO tuning on the
chosen reading's run (Tables 5.6-5.9), the 15-degree scenario (altitude
disturbance at 7 s), 55 degrees, and 55 degrees with mass uncertainty.
"""

import argparse

import matplotlib.pyplot as plt
import numpy as np

from quadctl.thesis.study import StudyConfig, section_backstepping

parser = argparse.ArgumentParser()
parser.add_argument("--quick", action="store_true", help="small tuning budget")
args = parser.parse_args()

section = section_backstepping(StudyConfig.make(quick=args.quick), progress=True)
for table in section.tables.values():
    print(table.to_markdown(), "\n")

# beyond the tables: the Lyapunov function of eq 4.36 along the 55-degree run
law, model = section.reading.controller(), section.reading.model()   # the chosen reading
print(law.describe()[:1500], "...")
trace = law.lyapunov(section.runs["55"]["thesis gains"], model=model)
print(f"V(0) = {trace.V[0]:.4g}, V(end) = {trace.V[-1]:.3g}, "
      f"max dV/dt = {np.max(trace.dV):.3g} (negative: V decreases)")
plt.show()  # Figures 5.9-5.20 (section.figures)

"""Order of the sphinx-gallery examples: a tour from the model to the studies
(used by ``conf.py`` as ``within_subsection_order``)."""

ORDER = (
    "plot_model_linearization.py",
    "plot_stepinfo_tables.py",
    "plot_pid_loop_report.py",
    "plot_lqr.py",
    "plot_apso_tuning.py",
    "plot_derived_laws.py",
    "plot_disturbance_uncertainty.py",
    "plot_robustness.py",
    "plot_waypoint_mission.py",
)


class ExampleOrder:
    """Sort key: the files of :data:`ORDER` first, in that order, then the rest by name."""

    def __init__(self, src_dir):
        self.src_dir = src_dir

    def __call__(self, filename):
        return (ORDER.index(filename) if filename in ORDER else len(ORDER), filename)

    def __repr__(self):
        return f"<{type(self).__name__}>"

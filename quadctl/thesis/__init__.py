"""The thesis's chapter-5 study: published numbers, scenarios, the sections of
the study (:mod:`quadctl.thesis.study`, returning data) and the report that
renders them (:mod:`quadctl.thesis.report`, behind ``quadctl reproduce``).  It
lives in the package so it works from an installed wheel."""

from .published import CHANNEL_TABLES, GAIN_TABLES, TABLES
from .report import Study, reproduce
from .scenarios import (REALISTIC_OMEGA_MAX, ROLL_TORQUE, THESIS_PARAMS, Z_FORCE, study_scenario,
                        thesis_model)
from .study import (PID_SPACE, StudyConfig, distance, section_backstepping, section_comparison,
                    section_embedded, section_pid, section_smc)

__all__ = ["reproduce", "Study", "StudyConfig", "distance", "thesis_model", "THESIS_PARAMS",
           "TABLES", "CHANNEL_TABLES",
           "GAIN_TABLES", "study_scenario", "REALISTIC_OMEGA_MAX", "Z_FORCE", "ROLL_TORQUE",
           "PID_SPACE", "section_pid", "section_backstepping", "section_smc",
           "section_comparison", "section_embedded"]

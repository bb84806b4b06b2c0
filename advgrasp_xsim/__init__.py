"""advgrasp-xsim: physical adversarial attacks on robotic grasps, checked in several physics engines.

Data flows one way: objects and grasps -> metrics -> attack -> backends/protocols -> reports.
Physics engines are imported lazily, so the analytic parts work with none installed.
"""

__version__ = "0.1.0"

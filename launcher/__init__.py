"""The launcher behind ``run_all.py``: launch descriptions (:mod:`launcher.description`),
process supervision (:mod:`launcher.supervise`), the referee (:mod:`launcher.referee`) and
the run itself (:mod:`launcher.run`)."""

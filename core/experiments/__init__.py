"""The experiment runner: configs, runs, ``compare``, results files, sweeps, reports, plots.

Modules (import them directly; this package imports nothing on its own):

* :mod:`~core.experiments.config` - :class:`RunConfig`, the one place options and defaults live
* :mod:`~core.experiments.inputs` - object, ground truth and hypotheses of a run
* :mod:`~core.experiments.probes` - the run's probe (the only module of ``core`` importing ``sim``)
* :mod:`~core.experiments.same_line` - a touch's line re-cast by the ideal probe
* :mod:`~core.experiments.run`, :mod:`~core.experiments.compare` - ``run`` and ``compare``
* :mod:`~core.experiments.results` - the results-files contract
* :mod:`~core.experiments.sweep`, :mod:`~core.experiments.report`, :mod:`~core.experiments.plots`
"""

"""The learned prior: an MC-dropout shape-completion network (Lundell et al. 2019 style).

* :mod:`core.prior.split`: which YCB scans and views are trained, held out, or neither;
* :mod:`core.prior.data`: (view, truth) pairs made through the project's own view pipeline;
* :mod:`core.prior.learned`: the shipped network run through onnxruntime (``learned`` extra).

Training (``train`` extra, torch) lives in :mod:`core.prior.network` and
:mod:`core.prior.train`; importing this package never imports torch or onnxruntime.
"""

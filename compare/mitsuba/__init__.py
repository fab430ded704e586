"""How a lightgap scene becomes Mitsuba: the layer below both renderers.

==================  ==========================================================
module              what it is for
==================  ==========================================================
``variants``        the one place that chooses (and probes) Mitsuba's variant,
                    and every version an output depends on
``mapping``         the Phong-term → Mitsuba table: BSDF and emitter dicts
``bsdf``            the ``lightgap_phong`` BSDF plugin (Lambert + energy-
                    normalised Phong / Blinn-Phong) and its NumPy reference
``meshes``          the one ``mi.Mesh`` upload both renderers use
``bridge``          Scene → the dict for ``mi.load_dict``, the sensor
==================  ==========================================================

The reference (:mod:`compare.reference`) loads the scene through
:mod:`~compare.mitsuba.bridge`; the local renderer (:mod:`compare.local`)
takes its sensor from there and its visibility mesh from
:mod:`~compare.mitsuba.meshes`. This layer imports neither renderer, nor the
metrics, the pipeline, the batch or the report: only :mod:`compare.scene`,
:mod:`compare.geometry`, :mod:`compare.errors` and :mod:`compare.lobes`.
Inside it, ``import mitsuba as mi`` is the real Mitsuba (absolute imports).
"""

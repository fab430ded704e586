"""One comparison: local frames and reference passes in, layers and metrics out.

:func:`assemble_layers` builds the layers of a scene point (the local images,
the reference's means and standard errors, the per-bounce images, the gap
images, the AOVs) and :func:`measure` measures them: the gap decomposition
with confidence intervals, the image metrics of each local image against the
reference, the significance maps. What is computed and stored comes from the
registries (docs/design.md §4): the gap components and their layers from
:data:`compare.metrics.COMPONENTS`, the image metrics and their maps from
:data:`compare.metrics.METRICS` (read when a comparison runs, so an entry
registered later is computed too).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..backends import LocalRender, ReferenceRender
from ..errors import PipelineError
from ..jsonable import plain
from ..reference.statistics import mean_and_stderr, stored_stderr
from ..scene import AreaLight, Scene
from .layers import LOCAL_MODES

if TYPE_CHECKING:
    from ..rungs import RungRender

#: The local modes rendered pass by pass, paired with the reference's passes (docs/design.md §2): the
#: decomposition's L and Lv, and the images the linear metrics measure against the global passes.
PAIRED_MODES = ("local", "local_gouraud", "local_flat", "local_shadowed")
#: Why every energy fraction of a black reference is undefined (its ``undefined`` entry).
NO_REFERENCE_ENERGY = "the reference has no energy (Σ Y(G) = 0): fractions of it are undefined"
#: Significance level (Benjamini–Hochberg false discovery rate) of the significance map.
SIGNIFICANCE_ALPHA = 0.05
#: The object group of the figures without emitters in view: ``gap.total[no_emitters]`` and so on.
NO_EMITTERS = "no_emitters"
#: Why such a figure is undefined.
NO_SURFACE_ENERGY = "the objects that emit no light have no reference energy in view: fractions of it are undefined"


def _json(value: Any) -> Any:
    return plain(value, finite=True)


def _mean(passes: np.ndarray) -> np.ndarray:
    return mean_and_stderr(passes)[0]


def decomposition_images(local: Mapping[str, LocalRender], ref: ReferenceRender, passes: bool,
                         rungs: Mapping[str, RungRender] | None = None) -> dict[str, np.ndarray]:
    """The decomposition's images (:data:`compare.metrics.components.IMAGES`) by name, as given.

    ``passes``: each image's passes where it has them, (P, H, W, 3) (the
    local ones paired with the reference's); otherwise the mean images.
    Images the renders lack are left out (their defaults apply: Lx is Lv, Ls
    and Ds zero; Lv is L without shadow rays).  The ``rungs``' images
    (:data:`~compare.metrics.gap_images.RUNG_IMAGES`) come as each rung gave
    them: passes paired with the reference's, or one image (whose mean is itself).
    """
    def pick(mean: np.ndarray | None, stack: np.ndarray | None) -> np.ndarray | None:
        return stack if passes and stack is not None else mean

    out: dict[str, np.ndarray | None] = {}
    base = local.get("local")
    shadowed = local.get("local_shadowed", base)
    if base is not None:
        out["local"] = pick(base.total, base.passes)
    if shadowed is not None:
        out["local_shadowed"] = pick(shadowed.total, shadowed.passes)
        out["local_exact_sky"] = pick(shadowed.exact_sky, shadowed.exact_sky_passes)
        out["local_sky"] = pick(shadowed.sky, shadowed.sky_passes)
    if ref.sky_passes is not None:
        out["sky_direct"] = ref.sky_passes if passes else _mean(ref.sky_passes)
    out["direct"] = ref.direct_passes if passes else _mean(ref.direct_passes)
    out["global"] = ref.global_passes if passes else _mean(ref.global_passes)
    for rung in (rungs or {}).values():
        for name, image in rung.images.items():
            out[name] = image if passes or image.ndim == 3 else _mean(image)
    return {name: x for name, x in out.items() if x is not None}


def _bounce_images(ref: ReferenceRender, passes: bool) -> dict[str, np.ndarray]:
    """G_1 … G_K by their component names (``global_k``), passes or means."""
    from ..metrics.components import bounce_image

    if ref.bounce_passes is None:
        return {}
    return {bounce_image(k + 1): (x if passes else _mean(x)) for k, x in enumerate(ref.bounce_passes)}


def assemble_layers(scene: Scene, local: Mapping[str, LocalRender], ref: ReferenceRender,
                    rungs: Mapping[str, RungRender] | None = None) -> dict[str, np.ndarray]:
    h, w = scene.camera.height, scene.camera.width
    layers: dict[str, np.ndarray] = {}
    for name in LOCAL_MODES:
        if name in local:
            layers[name] = np.asarray(local[name].total, dtype=np.float32)
    gp, dp = ref.global_passes, ref.direct_passes
    layers["direct"], layers["stderr_direct"] = mean_and_stderr(dp)
    if ref.sky_passes is not None:
        layers["direct_sky"], layers["stderr_direct_sky"] = mean_and_stderr(ref.sky_passes)
    layers["global"], layers["stderr_global"] = mean_and_stderr(gp)
    if ref.bounce_passes is not None and len(ref.bounce_passes):
        # bounce_passes are cumulative (G_k: at most k bounces); layer bounce k = G_k − G_{k−1}
        cumulative = np.asarray(ref.bounce_passes, dtype=np.float64)
        previous = np.zeros_like(cumulative[0])
        for k, passes in enumerate(cumulative):
            layers[f"bounce{k + 1}"], layers[f"stderr_bounce{k + 1}"] = mean_and_stderr(passes - previous)
            previous = passes
    shadowed = local.get("local_shadowed")
    if shadowed is not None and shadowed.sky is not None and ref.sky_passes is not None:
        layers["local_sky"] = np.asarray(shadowed.sky, dtype=np.float32)
    for rung in (rungs or {}).values():
        layers.update({name: np.asarray(image, dtype=np.float32) for name, image in rung.layers.items()})
    layers.update(gap_layers(local, ref, rungs))
    # object ids from the local renderer (the object most of a pixel's samples see: what the per-object
    # table uses); depth and world-space normal from the reference's AOVs, else from the local renderer
    base = local.get("local")
    aov = ref.aov
    object_id = base.object_id if base is not None and base.object_id is not None else aov.get("object_id")
    depth = aov.get("depth") if aov.get("depth") is not None else (base.depth if base is not None else None)
    normal = aov.get("normal") if aov.get("normal") is not None else (base.normal if base is not None else None)
    if depth is not None:
        layers["depth"] = np.nan_to_num(np.asarray(depth, dtype=np.float32).reshape(h, w), nan=0.0, posinf=0.0)
    if object_id is not None:
        layers["object_id"] = np.asarray(object_id).reshape(h, w).astype(np.uint32)
    if normal is not None:
        layers["normal"] = np.nan_to_num(np.asarray(normal, dtype=np.float32).reshape(h, w, 3))
    # every standard error as stored: to the precision its own sampling spread warrants, rounded up
    passes = int(np.shape(ref.global_passes)[0])
    for name in [n for n in layers if n.startswith("stderr_")]:
        layers[name] = stored_stderr(layers[name], passes)
    for name, a in layers.items():
        if a.shape[:2] != (h, w):
            raise PipelineError(f"layer {name!r} has shape {a.shape}, expected ({h}, {w}, ...)")
    return layers


def gap_layers(local: Mapping[str, LocalRender], ref: ReferenceRender,
               rungs: Mapping[str, RungRender] | None = None) -> dict[str, np.ndarray]:
    """The image of every registered gap component that has a layer, and its standard error, float32.

    Each image is its registry coefficients over the mean images in float64
    (:func:`compare.metrics.components.combine`), rounded once to float32;
    an image the renders lack is its default (without shadow rays Lv is L,
    without a sky Lx is Lv and Ls, Ds are 0), and a component that then
    vanishes has no layer.  Its standard error (``stderr_<layer>``) is that
    of its per-pass images, Σ c_i·(pass p of image i), over the passes: the
    paired passes' own spread, in which what two images share cancels
    (docs/design.md §4); none for a component of deterministic images.  It
    is never below the arithmetic's own rounding (:func:`rounding_floor`):
    a difference of two renders of the same light at the same samples is 0
    up to that, and no significance test may read more into it.
    """
    from ..metrics.components import COMPONENTS, combine, components_for

    means = {**decomposition_images(local, ref, False, rungs), **_bounce_images(ref, passes=False)}
    stacks = {**decomposition_images(local, ref, True, rungs), **_bounce_images(ref, passes=True)}
    bounces = 0 if ref.bounce_passes is None else len(ref.bounce_passes)
    parts = components_for(bounces, images=means)
    out = {}
    for c in parts:
        spec = COMPONENTS[c.name]
        if spec.layer is None or c.bounce is not None or not c.terms or c.fit is not None:
            continue
        values = {name: np.asarray(means[name], dtype=np.float64) for name, _ in c.terms}
        out[spec.layer] = combine(c.terms, values).astype(np.float32)
        noisy = [(name, coefficient) for name, coefficient in c.terms if stacks[name].ndim == 4]
        if noisy:
            per_pass = combine(noisy, {name: np.asarray(stacks[name], dtype=np.float64) for name, _ in noisy})
            floor = rounding_floor(c.terms, values, ref.spp)
            out[f"stderr_{spec.layer}"] = np.maximum(mean_and_stderr(per_pass)[1], floor).astype(np.float32)
    return out


def rounding_floor(terms: Sequence[tuple[str, float]], means: Mapping[str, np.ndarray], spp: int) -> np.ndarray:
    """γ_N·Σ|c_i|·X̄_i: how far rounding alone may move Σ c_i·X_i (float32, (H, W, 3)).

    Each image of a pass is a box filter of N = ``spp`` float32 samples per
    pixel (both renderers sum them in float32), so it holds its value to
    γ_N = N·u/(1 − N·u) relative (u the float32 unit roundoff, Higham §3.1);
    a combination of such images, to γ_N times the magnitude of its terms.
    """
    u = float(np.finfo(np.float32).eps) / 2
    n = max(int(spp), 1)
    gamma = n * u / (1.0 - n * u)
    magnitude = np.zeros(np.shape(means[terms[0][0]]))
    for name, c in terms:
        magnitude += abs(c) * np.abs(np.asarray(means[name], dtype=np.float64))
    return (gamma * magnitude).astype(np.float32)


def convergence_from_passes(ref: ReferenceRender) -> list[dict]:
    """Per-pixel relative standard error after 2, 3, … passes: √(mean over pixels of stderr²) / image mean.

    Averaged over every pixel, this estimate is steady even from two passes and
    falls as 1/√spp for an unbiased renderer; the image-mean error, with only
    P − 1 degrees of freedom, jumps about and would make a poor plot.
    """
    from ..reference.render import pixel_rms_rse

    gp = ref.global_passes
    return [_json({"passes": p, "spp": p * (ref.spp or 1), "error": pixel_rms_rse(gp[:p]),
                     "measure": "pixel-rms relative standard error"}) for p in range(2, gp.shape[0] + 1)]


def measure(scene: Scene, layers: Mapping[str, np.ndarray], local: Mapping[str, LocalRender],
            ref: ReferenceRender, rungs: Mapping[str, RungRender] | None = None,
            ) -> tuple[dict, list[dict], dict[str, np.ndarray]]:
    """Gap decomposition, image metrics, significance; the per-pixel maps as extra layers.

    Local images rendered at the reference passes' own samples are measured
    as paired passes (``test_passes``): pass p of both is left out together,
    and the noise corrections use the paired differences.
    """
    from .. import metrics as m

    metrics: dict[str, Any] = {}
    maps: dict[str, np.ndarray] = {}
    object_id = layers.get("object_id")
    rho_a = local["local"].ambient_reflectance if "local" in local else None
    gap, per_object = _decompose(scene, local, ref, object_id, rho_a, rungs)
    metrics.update(gap)
    linear, display = m.pipeline_metrics("linear"), m.pipeline_metrics("display")
    gp, dp = ref.global_passes, ref.direct_passes
    pairs = {"": ("local", gp), "local_gouraud": ("local_gouraud", gp), "local_flat": ("local_flat", gp),
             "local_shadowed|direct": ("local_shadowed", dp)}
    for suffix, (test_name, passes) in pairs.items():
        if test_name not in layers:
            continue
        test = layers[test_name]
        paired = local[test_name].passes if test_name in local else None
        if passes.shape[0] >= 3 and paired is not None:
            results = m.compute_all_with_noise(passes, test_passes=paired, names=linear)
        elif passes.shape[0] >= 3:
            results = m.compute_all_with_noise(passes, test, names=linear)
        else:
            results = m.compute_all(_mean(passes), test, names=linear)
        for name, res in results.items():
            metrics[name if not suffix else f"{name}[{suffix}]"] = _metric_dict(res)
    # Mitsuba's direct illumination against its global illumination, both noisy (paired passes): what
    # a perfect local model with exact shadows and light shapes would still miss.
    if gp.shape[0] >= 3 and dp.shape == gp.shape:
        for name, res in m.compute_all_with_noise(gp, test_passes=dp, names=linear).items():
            metrics[f"{name}[direct|global]"] = _metric_dict(res)
    # The display metrics' intervals recompute them on every jackknife replicate (P + 1 evaluations).
    stored = m.map_ranges()
    for name, res in m.compute_all_with_noise(gp, layers["local"], names=display, display=m.DisplayModel()).items():
        metrics[name] = _metric_dict(res)
        if res.map is not None and name in stored:
            maps[f"map_{name}"] = np.asarray(res.map, dtype=np.float32)
    significance, sig_metrics = significance_layers(layers, gp.shape[0])
    maps.update(significance)
    metrics.update(sig_metrics)
    return metrics, per_object, maps


def significance_layers(layers: Mapping[str, np.ndarray], passes: int) -> tuple[dict[str, np.ndarray], dict]:
    """Where each noisy gap component differs from 0 beyond the noise, and the fraction of pixels where it does.

    A component with a layer and a standard-error layer (docs/design.md §4:
    the spread of its per-pass images, paired passes), tested against 0
    (Student's t with P − 1 degrees of freedom, Benjamini–Hochberg over every
    pixel and channel): +1 where it is significantly positive, −1 negative.
    """
    from .. import metrics as m
    from ..metrics.components import COMPONENTS

    maps, metrics = {}, {}
    for spec in COMPONENTS.values():
        if spec.layer is None or spec.layer not in layers:
            continue
        se = f"stderr_{spec.layer}"
        if se not in layers:
            continue
        image = np.asarray(layers[spec.layer], dtype=np.float64)
        # the test takes two non-negative images whose difference is the component
        sig = m.significance_from_standard_error(np.maximum(image, 0.0), np.maximum(-image, 0.0),
                                                 standard_error=layers[se], passes=passes, alpha=SIGNIFICANCE_ALPHA)
        brighter = image @ m.LUMINANCE_WEIGHTS
        maps[f"significance_{spec.layer}"] = np.where(sig.significant, np.sign(brighter), 0.0).astype(np.float32)
        metrics[f"significance.{spec.layer}"] = _json({
            "value": sig.fraction, "count": sig.count, "explained_by_noise": sig.explained_by_noise,
            "unit": f"fraction of pixels where {spec.formula} differs from 0 beyond the noise",
            "parameters": {**dict(sig.parameters), "threshold_p": sig.threshold}})
    return maps, metrics


def _metric_dict(res: Any) -> dict:
    if hasattr(res, "to_dict"):
        d = res.to_dict()
    else:
        d = {"value": float(res)}
    d.pop("name", None)
    return _json(d)


def non_emissive_objects(scene: Scene) -> list[int]:
    """Ids (index + 1) of the objects that emit no light: neither an emissive material nor an area light's shape."""
    shapes = {light.object for light in scene.lights if isinstance(light, AreaLight)}
    return [i + 1 for i, o in enumerate(scene.objects)
            if not scene.material_of(o).is_emissive and o.name not in shapes]


def _group_metrics(group: str, entry: dict, names: Mapping[int, str]) -> dict:
    """A group's component fractions as metrics ``COMPONENT[GROUP]`` (the pixels of its objects only)."""
    from ..metrics.components import COMPONENTS

    parameters = {"objects": [names.get(i, str(i)) for i in entry.get("objects", [])],
                  "pixels": entry.get("pixels"), "energy_share": entry.get("energy_share"),
                  "pixels_left_out": "the background and every emissive object (what an emitter in view adds)"}
    energy = entry.get("energy_share")
    undefined = {} if isinstance(energy, float) and energy > 0 else {"undefined": NO_SURFACE_ENERGY}
    return {f"{spec.name}[{group}]": {**entry[spec.name], "unit": spec.unit, "parameters": parameters, **undefined}
            for spec in COMPONENTS.values() if spec.list_name is None and isinstance(entry.get(spec.name), dict)}


def _decompose(scene: Scene, local: Mapping[str, LocalRender], ref: ReferenceRender, object_id: np.ndarray | None,
               rho_a: np.ndarray | None, rungs: Mapping[str, RungRender] | None = None) -> tuple[dict, list[dict]]:
    """:func:`compare.metrics.decompose` → the ``gap.*`` metrics and the per-object table."""
    from ..metrics import IMAGES, decompose
    from ..metrics.components import COMPONENTS
    from ..metrics.display import luminance
    from ..metrics.gap_images import RUNG_IMAGES

    names = {i + 1: o.name for i, o in enumerate(scene.objects)}
    bounce = np.asarray(ref.bounce_passes) if ref.bounce_passes is not None else None
    groups = {NO_EMITTERS: non_emissive_objects(scene)} if object_id is not None else None
    given = decomposition_images(local, ref, True, rungs)
    images: dict[str, Any] = {IMAGES[name].argument: x for name, x in given.items() if name not in RUNG_IMAGES}
    ladder = {name: x for name, x in given.items() if name in RUNG_IMAGES}
    d = decompose(**images, rungs=ladder, bounce_passes=bounce, object_id=object_id, object_names=names,
                  ambient_reflectance=rho_a, object_groups=groups).to_dict()
    per_object = d.pop("per_object", {}) or {}
    per_group = d.pop("per_group", {}) or {}
    out: dict[str, Any] = {}
    # a black reference (lights off, camera looking away) is a valid scene; fractions of its energy are not
    undefined = {} if d.get("reference_energy", 0.0) > 0 else {"undefined": NO_REFERENCE_ENERGY}
    for spec in COMPONENTS.values():
        if spec.list_name is not None:  # one entry per bounce
            out[spec.list_name] = [{**b, **undefined} for b in d.get(spec.list_name) or []]
        elif spec.fit is None and d.get(spec.name):
            unit = {"unit": spec.unit} if spec.layer is not None else {}
            out[spec.name] = {**d[spec.name], **unit, **undefined}
    fit = d.get("ambient_fit")
    if fit:
        # the scalar of the fit: the luminance of the best constant ambient radiance c
        y = [float(luminance(np.asarray(fit[k], dtype=np.float64)))
             for k in ("radiance", "radiance_ci_low", "radiance_ci_high")]
        out["ambient_fit"] = {"value": y[0], "ci_low": min(y[1], y[2]), "ci_high": max(y[1], y[2]),
                              "unit": "W·m⁻²·sr⁻¹ (Rec. 709 luminance of c)", **fit}
        out["ambient_fit.residual"] = {**fit["residual"], "unit": "fraction of the reference energy", **undefined}
    out["gap.relmse"] = {"value": d.get("relmse"), "parameters": {**d.get("parameters", {}),
                                                                 "reference_energy": d.get("reference_energy")}}
    for group, entry in per_group.items():
        out.update(_group_metrics(group, entry, names))
    objects = []
    materials = {o.name: o.material for o in scene.objects}
    for name, entry in per_object.items():
        objects.append({"name": name, "material": materials.get(name, ""), **entry})
    objects.sort(key=lambda e: e.get("id", 0))
    return _json(out), _json(objects)

"""Resource limits: the memory a scene will need, estimated before it is built, and files read with a size cap.

Hostile or careless inputs must be refused with a message, not by the kernel's
OOM killer, a segfault in Mitsuba or a read that never ends. This module holds
the three kinds of guard:

===================  ==========================================================
guard                what it does
===================  ==========================================================
memory limit         :func:`memory_limit`: a fraction of the memory available
                     to this process (``/proc/meminfo``, the cgroup's
                     ``memory.max``), or ``LIGHTGAP_MEMORY_LIMIT``
geometry estimate    :func:`mesh_memory`, :func:`mesh_file_memory`: bytes an
                     object costs from its triangle and vertex counts (or its
                     mesh file's size), before anything is tessellated
render estimate      :func:`render_memory`, :func:`check_render_memory`: bytes
                     of the reference's passes, the local frames, the layers
                     and the metrics' working set
file reading         :func:`read_regular_file`: regular files only (never a
                     FIFO, a device or a directory), with a size cap
===================  ==========================================================

Notes
-----
Every factor below was measured on this project's pipeline (Linux, Mitsuba
3.9 ``llvm_ad_rgb``, NumPy 2.4) as the growth of the peak resident set size
(``ru_maxrss``) with the triangle count or the pixel count, then rounded up
by about 10 %. They are estimates of the right order, not bounds: the limit
keeps a quarter of the available memory (:data:`MEMORY_FRACTION`) for the
rest of the machine and for the estimates' error.
"""

from __future__ import annotations

import errno
import math
import os
import re
import stat
from typing import TYPE_CHECKING, Any

from .errors import ConfigError, InputFileError, SceneError, SceneIssue

if TYPE_CHECKING:
    from .scene import Scene

#: Environment variable that overrides the memory limit (bytes, or a number with K, M, G or T).
MEMORY_LIMIT_ENV = "LIGHTGAP_MEMORY_LIMIT"
#: Fraction of the available memory a scene may use by default.
MEMORY_FRACTION = 0.75
#: Where the kernel says how much memory is available, and a cgroup's (v2, then v1) limit and usage.
MEMINFO = "/proc/meminfo"
CGROUP_FILES = (("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
                ("/sys/fs/cgroup/memory/memory.limit_in_bytes", "/sys/fs/cgroup/memory/memory.usage_in_bytes"))

_UNITS = {"": 1, "B": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}
_SIZE_RE = re.compile(r"^\s*(\d+(?:\.\d*)?|\.\d+)\s*([KMGT]?)(?:I?B)?\s*$", re.IGNORECASE)


# --------------------------------------------------------------------------- sizes and the limit


def parse_size(text: str) -> int:
    """Bytes from ``"8G"``, ``"512M"``, ``"1.5GiB"``, ``"1000000"`` (K, M, G, T are powers of 1024).

    Raises
    ------
    ValueError
        ``text`` is not such a size, or is 0.
    """
    m = _SIZE_RE.match(text) if isinstance(text, str) else None
    if m is None:
        raise ValueError(f"{text!r} is not a size; expected a number of bytes, optionally with K, M, G or T "
                         "(powers of 1024), e.g. 8G or 512M")
    value = float(m.group(1)) * _UNITS[m.group(2).upper()]
    if not math.isfinite(value) or value < 1:
        raise ValueError(f"{text!r} is not a usable size; expected at least 1 byte")
    return int(value)


def format_size(n: float) -> str:
    """``1536`` → ``"1.5 KiB"``; binary units, one decimal."""
    n = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if abs(n) < 1024 or unit == "TiB":
            return f"{n:.0f} B" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    raise AssertionError("unreachable")


def _read_int_file(path: str) -> int | None:
    try:
        with open(path, encoding="ascii") as f:
            text = f.read(64).strip()
    except (OSError, UnicodeDecodeError):
        return None
    return int(text) if text.isdigit() else None  # cgroup v2 writes "max" for no limit


def available_memory() -> tuple[int, str]:
    """(bytes, where from): the memory this process may still use.

    The kernel's ``MemAvailable`` (``/proc/meminfo``), or free pages from
    ``os.sysconf`` where there is none, and at most what the cgroup's limit
    leaves (``memory.max − memory.current``; v1's ``limit_in_bytes``).
    """
    found, where = None, ""
    try:
        with open(MEMINFO, encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    found, where = int(line.split()[1]) * 1024, "as /proc/meminfo says"
                    break
    except (OSError, ValueError, IndexError):
        pass
    if found is None:
        try:
            found, where = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"), "its free pages"
        except (OSError, ValueError, AttributeError):
            found, where = 4 << 30, "assumed to be 4 GiB (the machine's is unknown)"
    for limit_file, usage_file in CGROUP_FILES:
        limit = _read_int_file(limit_file)
        if limit is not None and limit < (1 << 60):  # v1 writes a huge number for no limit
            left = max(0, limit - (_read_int_file(usage_file) or 0))
            if left < found:
                found, where = left, f"what the cgroup's limit of {format_size(limit)} leaves"
            break
    return found, where


def memory_limit() -> int:
    """The most memory, in bytes, one scene may be estimated to need.

    ``LIGHTGAP_MEMORY_LIMIT`` when set (``8G``, ``512M``, plain bytes), else
    :data:`MEMORY_FRACTION` of :func:`available_memory`.

    Raises
    ------
    ConfigError
        ``LIGHTGAP_MEMORY_LIMIT`` is set but malformed.
    """
    return memory_limit_explained()[0]


def memory_limit_explained() -> tuple[int, str]:
    """(bytes, how it was chosen), the second for messages."""
    text = os.environ.get(MEMORY_LIMIT_ENV)
    if text is not None and text.strip():
        try:
            return parse_size(text), f"{MEMORY_LIMIT_ENV}={text.strip()}"
        except ValueError as e:
            raise ConfigError(f"{MEMORY_LIMIT_ENV}: {e}") from None
    avail, where = available_memory()
    return int(avail * MEMORY_FRACTION), f"{MEMORY_FRACTION:.0%} of the available memory, {where}"


def over_limit_text(need: int, doing: str = "") -> str | None:
    """None if ``need`` bytes fit the limit.

    Else ``"about X [doing], more than the memory limit of Y (how chosen)"``.
    """
    limit, how = memory_limit_explained()
    if need <= limit:
        return None
    doing = f" {doing}" if doing else ""
    return f"about {format_size(need)}{doing}, more than the memory limit of {format_size(limit)} ({how})"


# --------------------------------------------------------------------------- reading files


def describe_os_error(e: BaseException) -> str:
    """A short reason for an error of ``os.stat``/``os.open`` on a path (no path in it)."""
    if isinstance(e, UnicodeError):
        return "the path cannot be encoded for this file system"
    if isinstance(e, ValueError):  # os functions: "embedded null byte"
        return "the path contains a NUL character"
    code = getattr(e, "errno", None)
    reasons: dict[int | None, str] = {
        errno.ENOENT: "file not found",
        errno.ELOOP: "too many levels of symbolic links (a symlink loop?)",
        errno.ENAMETOOLONG: "the file name is too long",
        errno.EACCES: "permission denied",
        errno.EPERM: "permission denied",
        errno.ENOTDIR: "a part of the path is not a directory",
        errno.EISDIR: "a directory, not a regular file",
        errno.ENXIO: "not a regular file (a socket or a device without a driver)",
    }
    return reasons.get(code, getattr(e, "strerror", None) or str(e))


def file_kind(mode: int) -> str:
    """What a non-regular file is, for messages: ``"a FIFO (named pipe)"``, ``"a directory"``, ..."""
    kinds = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
             (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))
    return next((text for test, text in kinds if test(mode)), "not a regular file")


def _has_nul(path: Any) -> bool:
    p = os.fspath(path)
    return (b"\0" if isinstance(p, bytes) else "\0") in p


def _open_regular(path: str | os.PathLike[str]) -> tuple[int, os.stat_result]:
    """Open ``path`` for reading if it is a regular file; (fd, fstat). Raises InputFileError."""
    if _has_nul(path):
        raise InputFileError(path, "the path contains a NUL character")
    try:
        st = os.stat(path)  # follows symbolic links; never opens anything
    except (OSError, ValueError) as e:
        raise InputFileError(path, describe_os_error(e)) from None
    if not stat.S_ISREG(st.st_mode):
        raise InputFileError(path, f"{file_kind(st.st_mode)}, not a regular file")
    try:
        # O_NONBLOCK: should a FIFO be swapped in after the stat, opening it does not wait for a writer
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOCTTY", 0))
    except (OSError, ValueError) as e:
        raise InputFileError(path, describe_os_error(e)) from None
    try:
        st = os.fstat(fd)
    except OSError as e:
        os.close(fd)
        raise InputFileError(path, describe_os_error(e)) from None
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise InputFileError(path, f"{file_kind(st.st_mode)}, not a regular file")
    return fd, st


def read_regular_file(path: str | os.PathLike[str], max_bytes: int, *, what: str = "the file") -> bytes:
    """The bytes of ``path`` if it is a regular file of at most ``max_bytes``.

    A symbolic link is followed; a directory, FIFO, device or socket is
    refused before it is opened (and after, should it have been swapped in),
    so nothing here blocks or reads without end.

    Parameters
    ----------
    path : str or path-like
    max_bytes : int
        Size cap; a larger file (or one that grows past it while read) is refused.
    what : str
        What the file is, for the size message (``"a scene file"``).

    Raises
    ------
    InputFileError
        With the reason: not found, a symlink loop, a NUL in the path, a name
        too long, permission denied, not a regular file, too large.
    """
    fd, st = _open_regular(path)
    try:
        if st.st_size > max_bytes:
            raise InputFileError(path, f"{format_size(st.st_size)}, more than the {format_size(max_bytes)} "
                                       f"{what} may have")
        chunks, total = [], 0
        while True:
            chunk = os.read(fd, max(1, min(max_bytes + 1 - total, max(st.st_size, 1 << 16) + 1)))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > max_bytes:
                raise InputFileError(path, f"grew past the {format_size(max_bytes)} {what} may have while it was read")
        return chunks[0] if len(chunks) == 1 else b"".join(chunks)
    except OSError as e:
        raise InputFileError(path, describe_os_error(e)) from None
    finally:
        os.close(fd)


def read_head(path: str | os.PathLike[str], n: int) -> bytes:
    """At most the first ``n`` bytes of a regular file (for a header); InputFileError as :func:`read_regular_file`."""
    fd, _ = _open_regular(path)
    try:
        return os.read(fd, n)
    except OSError as e:
        raise InputFileError(path, describe_os_error(e)) from None
    finally:
        os.close(fd)


def regular_file_size(path: str | os.PathLike[str]) -> int | None:
    """The size of ``path`` if it is a regular file, else None (reading it then says why)."""
    try:
        if _has_nul(path):
            return None
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return st.st_size if stat.S_ISREG(st.st_mode) else None


# --------------------------------------------------------------------------- geometry

#: Bytes per triangle and per vertex an object costs from validation to the end of a render: the
#: scene's float64/int64 arrays (twice: the pipeline re-validates the scene under its quality preset),
#: the transforms' copies, Mitsuba's float32 meshes and BVHs (the reference's scene and the local
#: renderer's ray caster), the local vertex stage and its Dr.Jit copies. Fitted to the peak RSS of a
#: preview render of a UV sphere of 2.1 and 4.2 million triangles: 436 B per triangle when smooth
#: (V ≈ F/2), 796 B faceted (the local vertex stage splits every corner: 3F vertices), i.e.
#: 292 B per face + 144 B per vertex (each of the scene's vertices and each of the local stage's).
BYTES_PER_FACE = 320
BYTES_PER_VERTEX = 160
#: Peak memory of parsing a mesh file, per byte of file: OBJ (Python lists per vertex and corner)
#: measured 7.2 B per byte for a 38 MiB file with normals, binary PLY 16-18 (plyfile's per-face
#: arrays): taken as 16 for OBJ files and PLY files whose header does not say their counts.
PARSE_BYTES_PER_FILE_BYTE = 16
#: PLY with element counts: 448 B per face and 64 per vertex while plyfile reads (measured 437 per face).
PLY_PARSE_BYTES_PER_FACE = 448
PLY_PARSE_BYTES_PER_VERTEX = 64
#: File bytes per triangle assumed for an OBJ (a face line "f 1201 1202 1305" is ~17 bytes and half a
#: vertex line ~15); fewer bytes per triangle mean more triangles than estimated, which the render
#: check (:func:`check_render_memory`, from the triangles actually read) then catches.
OBJ_BYTES_PER_TRIANGLE = 24


def mesh_memory(vertices: int, faces: int, smooth: bool) -> int:
    """Bytes an object of ``vertices`` and ``faces`` (triangles) costs until its render ends.

    See :data:`BYTES_PER_FACE`: a faceted object's local vertex stage has
    3 vertices per face, a smooth one the mesh's own.
    """
    local_vertices = vertices if smooth else 3 * faces
    return int(faces * BYTES_PER_FACE + (vertices + local_vertices) * BYTES_PER_VERTEX)


def mesh_file_max_bytes() -> int:
    """The size cap on one mesh file: what the memory limit lets it take to parse.

    Derived, not fixed: parsing costs about :data:`PARSE_BYTES_PER_FILE_BYTE`
    bytes per byte of file, so a file larger than the limit divided by that
    would exhaust the memory before its triangles were even counted.
    """
    return max(1 << 20, memory_limit() // PARSE_BYTES_PER_FILE_BYTE)


def ply_header_counts(head: bytes) -> tuple[int, int] | None:
    """(vertices, faces) from the ``element vertex N`` / ``element face N`` lines of a PLY header, if it has them."""
    end = head.find(b"end_header")
    if not head.startswith(b"ply") or end < 0:
        return None
    counts = {}
    for line in head[:end].split(b"\n"):
        parts = line.split()
        if len(parts) == 3 and parts[0] == b"element" and parts[2].isdigit():
            counts[parts[1]] = int(parts[2])
    if b"vertex" not in counts or b"face" not in counts:
        return None
    return counts[b"vertex"], counts[b"face"]


def mesh_file_memory(size: int, smooth: bool, counts: tuple[int, int] | None = None) -> int:
    """Bytes to read a mesh file of ``size`` bytes and render what it holds.

    With ``counts`` (a PLY header's vertices and faces, faces taken as
    triangles) the parse and the object are estimated from them; otherwise
    from the size (:data:`PARSE_BYTES_PER_FILE_BYTE`, :data:`OBJ_BYTES_PER_TRIANGLE`).
    """
    if counts is not None:
        v, f = counts
        return int(f * PLY_PARSE_BYTES_PER_FACE + v * PLY_PARSE_BYTES_PER_VERTEX) + mesh_memory(v, f, smooth)
    f = size // OBJ_BYTES_PER_TRIANGLE
    return int(size * PARSE_BYTES_PER_FILE_BYTE) + mesh_memory(f // 2, f, smooth)


# --------------------------------------------------------------------------- rendering

#: Mitsuba's and Dr.Jit's own memory when a render starts (LLVM, compiled kernels): ~110 MiB measured.
RENDER_OVERHEAD = 256 << 20
#: Bytes per pixel of one RGB float32 image.
RGB32 = 12
#: Mitsuba's film per render (the image block's RGB, alpha and weight, the developed image, NumPy's copy).
FILM_BYTES_PER_PIXEL = 48
#: One local frame: total, ambient, diffuse, specular, emission and ρ_a, RGB float32.
LOCAL_FRAME_BYTES_PER_PIXEL = 6 * RGB32
#: The local geometric buffers shared by the frames (depth, normal, alpha, object id).
LOCAL_BUFFER_BYTES_PER_PIXEL = 24
#: Per local sub-pixel sample: its ray and hit face (48 B, measured 55 B with one shadow-casting
#: light), and per shadow-casting light its visibility (8 B).
LOCAL_BYTES_PER_SAMPLE = 48
LOCAL_BYTES_PER_SAMPLE_AND_LIGHT = 8
#: The metrics' working set (decomposition blocks, jackknife replicates of SSIM and FLIP, colour
#: conversions, significance): 1160-1500 B per pixel measured, beyond the layers and the passes.
METRICS_BYTES_PER_PIXEL = 1536


#: Most local samples per pixel one frame takes at once (compare.local.passes.LOCAL_SHARE; a pass of more
#: samples is rendered in shares of this many).
LOCAL_SHARE = 64
#: Local images kept pass by pass, paired with the reference's (compare.comparison.PAIRED_MODES, and the
#: exact-sky Lx and Ls of the shadowed Phong frame).
LOCAL_PAIRED_STACKS = 6
#: Images of the ladder's rungs kept pass by pass next to them (compare.radiosity.rung: R, float32), and their
#: layers (radiosity, radiosity_gather and its stderr, two gaps and their stderr: RGB; two significance maps).
#: The radiosity solution itself is checked against the limit when its patches are cut (compare.radiosity.patches).
RUNG_PAIRED_STACKS, RUNG_RGB_LAYERS, RUNG_MAPS = 1, 7, 2
#: With mirrors or glass (compare.whitted, compare.probes): W, We and Le kept pass by pass, and their layers
#: (whitted, local_probe, reflection and its two parts with their stderr, and the flat and Gouraud variants
#: local_probe_flat, local_probe_gouraud, whitted_flat: RGB; three significance maps).
SPECULAR_PAIRED_STACKS, SPECULAR_RGB_LAYERS, SPECULAR_MAPS = 3, 11, 3
#: The flat and Gouraud variants' float64 sums over the passes while the rungs render (compare.local.passes.
#: stack_passes): three RGB images.
SPECULAR_VARIANT_SUMS = 3
#: Whitted's tree of rays, per pixel and sample of a share (at most WHITTED_SHARE = 32 samples at once,
#: compare.whitted.passes): 173-242 B measured on smallpt (a mirror and a glass ball, depth 8).
WHITTED_BYTES_PER_SAMPLE, WHITTED_SHARE = 256, 32
#: Texels of one reflection probe (6 faces of compare.probes.render.PROBE_SIZE² texels), rendered like a local
#: frame of that many pixels at one sample each and kept for the frame.
PROBE_TEXELS = 6 * 256 * 256


def render_memory_parts(width: int, height: int, *, passes: int, bounces: int, local_spp: int,
                        local_frames: int = 6, shadow_lights: int = 1, measure: bool = True,
                        spp: int = 0, specular_objects: int = 0) -> dict[str, int]:
    """The bytes of each phase of one render (see :func:`render_memory`), by name.

    ``specular_objects``: the mirrors and glass objects, each with its reflection probe, whose scene Whitted
    ray tracing and the probes render too (their paired images, layers, ray trees and cube maps).
    """
    px = int(width) * int(height)
    # global, K cumulative bounce images and the sky's direct light, per pass
    stacks = passes * (bounces + 2) * px * RGB32
    reference = stacks + px * FILM_BYTES_PER_PIXEL
    local = 0
    paired = 0
    if local_frames:
        # a frame takes the reference pass's samples in shares (JIT variants) or its own local_spp (scalar)
        samples = max(min(int(spp), LOCAL_SHARE), int(local_spp))
        local = px * (local_frames * LOCAL_FRAME_BYTES_PER_PIXEL + LOCAL_BUFFER_BYTES_PER_PIXEL
                      + samples * (LOCAL_BYTES_PER_SAMPLE + shadow_lights * LOCAL_BYTES_PER_SAMPLE_AND_LIGHT)
                      + local_frames * 4 * 8 * 3)  # each mode's float64 sums (mean, pass, ρ_a, sky)
        specular_stacks = SPECULAR_PAIRED_STACKS if specular_objects else 0
        paired = passes * (LOCAL_PAIRED_STACKS + RUNG_PAIRED_STACKS + specular_stacks) * px * RGB32
    # the local frames render after the reference, next to its passes; their paired passes stay
    kept = px * (local_frames * RGB32 + RGB32 + 12) + paired if local_frames else 0
    parts = {"the reference passes": reference, "local rendering": stacks + local + paired}
    if local_frames and specular_objects:
        probes = specular_objects * PROBE_TEXELS * RGB32
        probe_frame = PROBE_TEXELS * (LOCAL_FRAME_BYTES_PER_PIXEL + LOCAL_BUFFER_BYTES_PER_PIXEL
                                      + LOCAL_BYTES_PER_SAMPLE + shadow_lights * LOCAL_BYTES_PER_SAMPLE_AND_LIGHT)
        tree = px * min(max(int(spp), 1), WHITTED_SHARE) * WHITTED_BYTES_PER_SAMPLE
        sums = SPECULAR_VARIANT_SUMS * px * 3 * 8
        parts["Whitted ray tracing and the reflection probes"] = (stacks + kept + probes + sums
                                                                  + max(probe_frame, tree))
    if measure:
        # layers: local frames, local sky, direct, direct sky, global, 3 stderr, 2 per bounce, 6 gaps and their
        # stderr (RGB); depth, object id, 5 metric maps, 6 significance maps (one float32 channel)
        specular_layers = (SPECULAR_RGB_LAYERS, SPECULAR_MAPS) if specular_objects else (0, 0)
        layers = px * ((local_frames + 17 + RUNG_RGB_LAYERS + specular_layers[0] + 2 * bounces) * RGB32
                       + (13 + RUNG_MAPS + specular_layers[1]) * 4)
        # assembling the layers: the bounce stacks as float64 (K·P) and float64 differences, copies and
        # variance temporaries of one stack (4·P), next to everything above
        parts["the assembly of the layers"] = kept + stacks + layers + passes * (bounces + 4) * px * 2 * RGB32
        parts["the metrics"] = kept + stacks + layers + px * METRICS_BYTES_PER_PIXEL
    else:
        # NumPy's copy of the image and the EXR writer's channels
        parts["writing the image"] = reference + 2 * px * RGB32
    return parts


def render_memory(width: int, height: int, *, passes: int, bounces: int, local_spp: int, local_frames: int = 6,
                  shadow_lights: int = 1, geometry: int = 0, measure: bool = True, spp: int = 0) -> int:
    """Estimated peak bytes of rendering and measuring one scene (one sweep point).

    The largest phase of :func:`render_memory_parts` plus the geometry and
    Mitsuba's own overhead (:data:`RENDER_OVERHEAD`). The phases, with
    P = ``passes``, K = ``bounces``, S = ``local_spp``, N = width·height:

    ================  =======================================================
    reference passes  P·(K+2)·N·3·4 B (the global, bounce and sky stacks of
                      :class:`compare.reference.ReferenceRenderer`) + the film
    local renderer    next to those: frames · (72 + 96) B + 24 B + S · (48 +
                      8·lights) B per pixel, S = min(spp, 64) (the reference
                      pass's samples, in shares) or ``local_spp`` (scalar),
                      and its paired passes, 6·P·N·3·4 B
    layers            + the layers + the bounce stacks as float64 and the
                      float64 temporaries of one stack (:mod:`compare.pipeline`)
    metrics           + the layers + 1536 B per pixel (:mod:`compare.metrics`)
    mirrors, glass    W, We, Le pass by pass with the local ones; next to the
                      reference: the probes (6·256²·12 B each) and Whitted's
                      tree of rays, min(spp, 32) · 256 B per pixel
    ================  =======================================================

    Parameters
    ----------
    width, height : int
        Pixels (after any quality preset).
    passes : int
        Reference passes kept in memory: with a target error, the most the
        renderer may take (its ``max_passes``).
    bounces : int
        Per-bounce images K.
    local_spp : int
        Sub-pixel samples of the local renderer when it takes its own
        (scalar variants).
    local_frames : int
        Local frames rendered (6: three shadings, with and without shadows);
        0 for a reference image alone (``lightgap render``).
    shadow_lights : int
        Lights that cast shadow rays in the local renderer (all but ambient ones).
    geometry : int
        Bytes of the scene's objects (:func:`scene_geometry_memory`).
    measure : bool
        Whether the layers and metrics follow (False: one image written to a file).
    spp : int
        Reference samples per pixel per pass (the local frames take them, at
        most 64 at once).
    """
    parts = render_memory_parts(width, height, passes=passes, bounces=bounces, local_spp=local_spp,
                                local_frames=local_frames, shadow_lights=shadow_lights, measure=measure, spp=spp)
    return RENDER_OVERHEAD + int(geometry) + max(parts.values())


def scene_geometry_memory(scene: Scene) -> int:
    """Bytes of a validated scene's objects until a render ends (:func:`mesh_memory` of each)."""
    return sum(mesh_memory(o.mesh.vertex_count, o.mesh.face_count, o.mesh.normals is not None) for o in scene.objects)


def check_render_memory(scene: Scene, *, passes: int | None = None, bounces: int | None = None,
                        local_spp: int | None = None, local_frames: int = 6, measure: bool = True) -> str | None:
    """None if rendering ``scene`` fits the memory limit, else the message (for the key ``camera.resolution``).

    Parameters
    ----------
    scene : compare.scene.Scene
        The scene as it will be rendered (after the quality preset).
    passes, bounces, local_spp : int, optional
        Default: the scene's ``[render]`` settings. With a target error give
        the most passes the reference may render.
    local_frames, measure
        As in :func:`render_memory` (``0`` and ``False`` for ``lightgap render``).

    Raises
    ------
    ConfigError
        ``LIGHTGAP_MEMORY_LIMIT`` is malformed.
    """
    r = scene.render
    passes = r.passes if passes is None else passes
    bounces = r.bounces if bounces is None else bounces
    local_spp = r.local_spp if local_spp is None else local_spp
    cam = scene.camera
    lights = sum(1 for light in scene.lights if light.type != "ambient")
    geometry = scene_geometry_memory(scene)
    specular = sum(1 for o in scene.objects if scene.material_of(o).is_delta)
    parts = render_memory_parts(cam.width, cam.height, passes=passes, bounces=bounces, local_spp=local_spp,
                                local_frames=local_frames, shadow_lights=lights, measure=measure,
                                spp=r.spp if local_frames else 0, specular_objects=specular)
    need = RENDER_OVERHEAD + geometry + max(parts.values())
    over = over_limit_text(need)
    if over is None:
        return None
    phase = max(parts, key=parts.__getitem__)
    if measure:
        what = f"{passes} passes, {bounces} bounces and {local_spp} local samples per pixel"
        lower = "the resolution, the passes, the bounces or the local samples"
    else:
        what, lower = "one image", "the resolution"
    return (f"{cam.width}x{cam.height} pixels with {what} need {over}, at the peak during {phase}; "
            f"lower {lower}, or raise {MEMORY_LIMIT_ENV}")


def require_render_memory(scene: Scene, **kwargs: Any) -> None:
    """:func:`check_render_memory`, raising a :class:`~compare.errors.SceneError` at ``camera.resolution``."""
    message = check_render_memory(scene, **kwargs)
    if message is not None:
        raise SceneError([SceneIssue(str(scene.source), "camera.resolution", message)])

"""The method interface of the benchmark, and the registry of methods.

A method is given the frontal input view and its camera (:class:`MethodInput`) and returns a coloured
reconstruction (:class:`Reconstruction`: a point cloud and/or a mesh, in the normalised world frame of
``docs/conventions.md``). It may also synthesize images at given cameras (``synthesizes = True``); a method that
does not is scored on renders of its reconstruction, and the results say which. That is the whole contract::

    class MyMethod(gceval.methods.Method):
        '''One line that `gceval methods` shows.'''
        def reconstruct(self, inp: MethodInput) -> Reconstruction: ...
        # optional:
        synthesizes = True
        def synthesize(self, inp: MethodInput, cameras: list[Camera]) -> list[np.ndarray]: ...

Built-ins are listed in :data:`BUILTINS`; a package adds its own through the entry-point group ``gceval.methods``,
and ``gceval run --method mypkg.module:MyMethod`` runs any class directly. A method is constructed with the run's
:class:`gceval.config.MethodOptions` (the flags of `gceval run`) and may ignore what it does not use; it names the
sections of it that it reads in ``option_sections`` (``ours``: :class:`~gceval.config.OursOptions`,
:class:`~gceval.config.ShapePriorOptions`, :class:`~gceval.config.MeshingOptions`), which
``gceval run --method NAME --help`` lists and ``summary.json`` records (``method.options_read``).

A method's own options: a class attribute ``Options``, a config dataclass (:class:`gcdata.config.Config` with
:func:`gcdata.config.key` fields, each with its default and help). They are set with
``--method-option KEY=VALUE ...`` (or the ``method_option`` list in YAML), validated against that dataclass (an
error names the key), listed by ``gceval run --method NAME --help``, recorded in ``summary.json``
(``method.method_options``) and in the results' fingerprint, and given to the constructor as ``method_options``::

    @dataclass
    class MyOptions(Config):
        steps: int = key(50, help="denoising steps", ge=1)

    class MyMethod(Method):
        Options = MyOptions
        def reconstruct(self, inp):
            n = self.method_options.steps
"""
from __future__ import annotations

import abc
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from gcdata.camera import Camera

from ..types import ColoredMesh  # noqa: F401  (re-exported: part of the methods' interface)
from ..registry import Registry

BUILTINS = {
    "ours": "gceval.methods.ours:Ours",
    "oracle": "gceval.methods.ours:Oracle",
    "mirror": "gceval.methods.mirror:Mirror",
    "precomputed": "gceval.methods.precomputed:Precomputed",
    "command": "gceval.methods.command:Command",
}
METHODS = Registry("method", "gceval.methods", BUILTINS, requires="reconstruct")


@dataclass(frozen=True)
class GroundTruth:
    """What a method that declares ``uses_ground_truth`` (an upper bound, such as the oracle) is given: the asset's
    protocol render folder (a :class:`gcdata.layout.render.AssetDir`: its mesh, settings and images) and how the
    protocol renders it (samples per pixel, the seed of its render noise). The method renders what it needs itself
    (:class:`gceval.completers.oracle.GroundTruthRenderer`); the scorer knows nothing of how."""

    asset_dir: object
    spp: int
    seed: int


@dataclass
class MethodInput:
    """What a method sees of one test asset: the frontal view and its camera, nothing else."""

    asset_id: str
    image: np.ndarray  # (H,W,4) float32 in [0, 1]: stored sRGB colour, straight alpha (the input view I_0)
    camera: Camera  # its camera: OpenCV axes, normalised world (Y up, front +Z, garment around the origin)
    seed: int  # for the method's own random choices (recorded in the results)
    workdir: Path  # scratch space for this asset (kept with the results)
    ground_truth: GroundTruth | None = None  # only for methods with ``uses_ground_truth`` (the oracle)
    targets: dict | None = None  # {view name: Camera} of the protocol's views (where they are scored)
    time_limit_s: float | None = None  # the run's method_timeout_s (a method running a subprocess bounds it by this)
    protocol: object | None = None  # the gceval.protocol.Protocol scored under (None: the default protocol)

    def protocol_or_default(self):
        from ..protocol import DEFAULT_PROTOCOL, PROTOCOLS

        return self.protocol or PROTOCOLS[DEFAULT_PROTOCOL]


@dataclass
class Reconstruction:
    """A method's 3D output: points and/or a mesh, coloured, in the normalised world frame."""

    points: np.ndarray | None = None  # (N,3)
    colors: np.ndarray | None = None  # (N,3) stored sRGB in [0, 1]
    normals: np.ndarray | None = None  # (N,3) unit, optional (used to mesh the points)
    mesh: ColoredMesh | None = None
    mesh_file: Path | None = None  # or a mesh file any gcdata loader reads (OBJ+MTL, GLB, PLY, USD), rendered as is
    info: dict = field(default_factory=dict)  # anything the method wants recorded (completers used, timings)


class Method(abc.ABC):
    """Base class of benchmark methods (see the module docstring)."""

    uses_ground_truth = False  # True only for upper bounds that look at the ground truth (the oracle)
    synthesizes = False  # True: synthesize() gives the novel views that are scored
    #: the method's own options: a config dataclass, or None (see the module docstring)
    Options: ClassVar[type | None] = None
    #: the sections of the run's :class:`gceval.config.MethodOptions` this method reads (config dataclasses)
    option_sections: ClassVar[tuple[type, ...]] = ()

    def __init__(self, options=None, method_options=None):
        self.options = options
        self.method_options = method_options if method_options is not None or self.Options is None else self.Options()

    @abc.abstractmethod
    def reconstruct(self, inp: MethodInput) -> Reconstruction:
        """The coloured reconstruction of ``inp``'s garment."""

    def can_synthesize(self, inp: MethodInput) -> bool:
        """Whether :meth:`synthesize` gives this asset's novel views (default: the class's ``synthesizes``)."""
        return self.synthesizes

    def synthesize(self, inp: MethodInput, cameras: list[Camera]) -> list[np.ndarray]:
        """One (H,W,4) float image per camera (stored sRGB, straight alpha), after :meth:`reconstruct`."""
        raise TypeError(f"{type(self).__name__} does not synthesize novel views (synthesizes = False)")

    def describe(self) -> dict:
        """What the results record about this method's configuration."""
        return {}

    @classmethod
    def options_read(cls) -> list[str]:
        """The keys of the run's options this method reads: those of its ``option_sections``, in order."""
        import dataclasses

        keys = [f.name for s in cls.option_sections for f in dataclasses.fields(s)]
        return list(dict.fromkeys(keys))

    @classmethod
    def variant_name(cls, options, defaults) -> list[str]:
        """The parts a run of this method adds to its results folder's default name (``gceval run`` without
        ``--name``) for the options that make it a variant: ``options`` against ``defaults`` (both
        :class:`gceval.config.MethodOptions`). None by default; ``ours`` names its completers, trajectory and step."""
        return []

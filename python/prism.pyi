"""prism: a compositor for render passes with its own ray tracer (docs/python.md)."""
from os import PathLike
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, TypeVar, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, PathLike]
_Box = Tuple[int, int, int, int]
_F = TypeVar("_F", bound=Callable[..., Any])

class Error(Exception):
    """What the CLI prints after 'prism: error:', naming the file, node, parameter and JSON path."""

class Image:
    """Named float channels in layers, a header, a data and a display window."""
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def channels(self) -> List[str]:
        """Every channel's full name ('diffuse.R'), in order."""
    @property
    def layers(self) -> List[str]:
        """The layers in channel order; the unprefixed R G B A are 'beauty'."""
    @property
    def header(self) -> Dict[str, Any]:
        """attributes (JSON ones parsed), camera (or None), data_window, display_window."""
    @property
    def data_window(self) -> _Box: ...
    @property
    def display_window(self) -> _Box: ...
    def __getitem__(self, layer: str) -> npt.NDArray[np.float32]:
        """A layer as (H, W, C): a read-only view for one channel, a copy for more."""
    def channel(self, name: str) -> npt.NDArray[np.float32]:
        """One channel as a read-only (H, W) view of the image's memory."""
    def __contains__(self, layer_or_channel: str) -> bool: ...

def read(path: _Path) -> Image:
    """Reads an image (EXR: every channel and the header; other formats: R G B (A))."""

def write(
    path: _Path,
    image: Union[Image, Mapping[str, npt.ArrayLike]],
    compression: str = "zip",
    pixel_type: str = "float",
    parts: str = "single",
) -> None:
    """Writes an Image or {'diffuse': (H, W, 3), 'depth.Z': (H, W)} atomically, as the CLI writes."""

class Graph:
    """A graph loaded once and evaluated many times; results are cached by node hash."""
    @staticmethod
    def load(path: _Path, sets: Sequence[str] = ..., out_dir: _Path = "out") -> "Graph": ...
    @staticmethod
    def from_dict(graph: Mapping[str, Any], base_dir: _Path = ".", out_dir: _Path = "out") -> "Graph": ...
    def set(self, target: str, value: Any) -> None:
        """Sets 'node.param', validated as the CLI validates a file; on error nothing changes."""
    def evaluate(self, node: str, channels: Sequence[str] = ..., preview: bool = ...,
                 size: Optional[Tuple[int, int]] = ...) -> Image: ...
    def run(self) -> List[str]:
        """Runs the graph as prism run does; returns the files written."""
    @property
    def document(self) -> Dict[str, Any]: ...
    @property
    def nodes(self) -> List[str]: ...
    def describe(self) -> Dict[str, Any]: ...
    def compute_counts(self) -> Dict[str, int]: ...
    def counters(self, node: str) -> Dict[str, float]:
        """The statistics of the node's last compute (prism run --stats); empty before it computes."""
    @property
    def kept_bytes(self) -> int:
        """Bytes that ops keep across evaluations (a relight's geometry)."""
    def save(self, path: _Path) -> str: ...

def render(
    scene: Union[_Path, Mapping[str, Any]],
    passes: Sequence[str] = ...,
    spp: int = 0,
    size: Optional[Tuple[int, int]] = None,
    frame: Optional[int] = None,
    seed: int = 0,
) -> Image:
    """Renders a scene file or dict into an Image of the passes asked for (all: empty)."""

def nodes() -> List[Dict[str, Any]]:
    """Every op's spec as data, as `prism nodes` lists them."""

def set_threads(threads: int) -> None:
    """Threads for what follows; 0: all cores."""

def threads() -> int: ...

def op(
    inputs: Sequence[str],
    params: Mapping[str, Any] = ...,
    channels: Sequence[str] = ...,
    name: Optional[str] = None,
) -> Callable[[_F], _F]:
    """Registers fn(*inputs, **params) -> (H, W, C) float32 as an op, for graphs made later in this process."""

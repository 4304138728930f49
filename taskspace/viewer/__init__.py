"""Live 3-D view of an arm in meshcat (meshcat itself is imported only when a viewer is made)."""

from ..viewer_base import Viewer
from .meshcat_viewer import MeshcatViewer

__all__ = ["MeshcatViewer", "Viewer"]

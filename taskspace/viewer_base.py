"""The viewer protocol that :func:`~taskspace.simulate` calls during a run.

A viewer is any object with an ``update`` method; :class:`~taskspace.MeshcatViewer`
(also when shown inline in a Jupyter notebook) is one, and so is a class of your own
that plots, streams or logs the arm's motion:

.. code-block:: text

    viewer.update(t, q, x, x_des)       every VIEWER_PERIOD of simulated time

The arrays are copies, so a viewer may keep them. An exception raised by ``update`` is
caught by ``simulate``: it warns once (:class:`~taskspace.ViewerWarning`) and the run goes
on without the viewer.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from ._typing import FloatArray


@runtime_checkable
class Viewer(Protocol):
    """What :func:`~taskspace.simulate` needs from its ``viewer=``: one ``update`` method."""

    def update(self, t: float, q: FloatArray, x: FloatArray, x_des: FloatArray) -> object:
        """Show the arm at one sample of the run.

        Parameters
        ----------
        t :
            Simulated time [s].
        q :
            True joint configuration (nq,) [rad or m].
        x :
            Measured task position (task_dim,) (NaN while the camera has no frame).
        x_des :
            Desired task position (task_dim,).

        Returns
        -------
        object
            Ignored by ``simulate`` (:meth:`~taskspace.MeshcatViewer.update` returns
            whether it drew a frame).
        """


__all__ = ["Viewer"]

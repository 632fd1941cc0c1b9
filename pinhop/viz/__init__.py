"""meshcat views of the acrobot: a self-contained HTML animation and a live viewer.

This is the only pinhop module that imports meshcat (lazily, inside functions, so that
``import pinhop`` stays fast). Both views draw the same scene: the robot's visual geometry
placed from ``pinocchio.updateGeometryPlacements``, a ground block (its top face is z = 0) with
a tick every 0.5 m and a distance label every metre, the contact force lambda of eq. (6) (the
force of the ground on the robot at the foot, see :mod:`pinhop.contact`) as a green arrow from
the foot, and the name of the current phase as a text label above the robot. The camera
looks at the sagittal x-z plane from -y (x to the right, z up, as in every pinhop figure); it
either frames the whole motion or, for long gaits, follows the centre of mass horizontally.

The HTML is built without a meshcat server: the scene commands are recorded, packed with
msgpack and replayed synchronously by meshcat's viewer script, which is inlined in the file,
so the page needs no network at all. The live viewer runs meshcat's server
(``meshcat.Visualizer()``), prints its URL and plays a trajectory at real time; its server
process is killed by :meth:`LiveViewer.close` (also on ``with`` exit). The server runs in its
own session, so it would outlive its parent; while a viewer is open in the main thread, SIGTERM
(``kill``, ``timeout``) and SIGHUP (a closed terminal) raise ``SystemExit(128 + signal)`` in
the parent, as Ctrl-C raises KeyboardInterrupt, so the ``with`` block closes the server and the
process ends with the shell's code for that signal. (SIGKILL cannot be caught.)
"""

from pinhop.viz.html import write_html, write_trajectory_html
from pinhop.viz.live import LiveViewer, play_live
from pinhop.viz.scene import ViewerError

__all__ = ["LiveViewer", "ViewerError", "play_live", "write_html", "write_trajectory_html"]

r"""Two cameras to 3-D (thesis §5.3, eqs. (5.2)-(5.5), for any angle between the cameras).

Geometry, seen from above (Fig 5.4-5.5). The origin is the tube's resting centreline at each height.

* The **right camera** looks along $+y$; its image columns run along $+x$. So $x$ is the right camera's
  horizontal image axis (positive to the right in its image) and $y$ the depth, positive away from the
  right camera.
* The **left camera** stands to the left, its line of sight turned by $\theta$ about the vertical axis
  towards $+x$, i.e. along $(\sin\theta, \cos\theta)$; its image columns run along
  $\hat w = (\cos\theta, -\sin\theta)$. It measures
  $$ w = x\cos\theta - y\sin\theta. $$
* $z$ is the image row: height measured **downwards** from the top of the image (row 0, the fixed end).
  With $z$ down, $(x, y, z)$ is a left-handed triple; $(x, y, -z)$ is right-handed.

Both displacements are **rest-corrected**, in pixels: the centreline column of a frame minus the
centreline column of that camera's rest frame in the same row (`rest_corrected`), which also removes a
small camera tilt (§5.2, Fig 5.3). Both cameras must have the same pixel scale at the tube.

Infinite parallax (5.2): each camera is taken to be so far away that its rays are parallel, so it
measures the orthogonal projection of the centre onto its image axis. Then $x = x_d$ (the right camera)
and, solving for $y$,
$$ y = \frac{x\cos\theta - w}{\sin\theta}, $$
which for $\theta = 30°$ is (5.3)-(5.5): $y_{intercept} = -2w_d$, $y_a = \sqrt3 x_d$,
$y_d = \sqrt3\,x_d - 2w_d$.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["to_xyz", "project", "rest_corrected"]


@jax.jit
def _to_xy(x_right, w_left, angle_rad):
    x = x_right
    return x, (x * jnp.cos(angle_rad) - w_left) / jnp.sin(angle_rad)


def to_xyz(x_right, w_left, angle_deg: float = 30.0):
    r"""The horizontal position $(x, y)$ of the tube from the two cameras' displacements (5.5).

    `x_right`, `w_left`: rest-corrected displacements in pixels (column minus rest column, positive to
    the right in each camera's image; see the module docstring), any equal shapes, NaN where a camera
    saw no tube. `angle_deg`: the angle $\theta$ between the two cameras' lines of sight (30° in the
    thesis). Returns JAX arrays `(x, y)` in pixels: $x = x_d$, $y = (x\cos\theta - w)/\sin\theta$
    ($= \sqrt3 x - 2w$ at 30°). Elementwise; NaN in either input gives NaN. The height $z$ is the row.
    """
    return _to_xy(jnp.asarray(x_right), jnp.asarray(w_left), jnp.deg2rad(jnp.float64(angle_deg)))


def project(x, y, angle_deg: float = 30.0):
    r"""The forward model of `to_xyz`: the displacements `(x_right, w_left)` the cameras measure.

    $x_{right} = x$, $w_{left} = x\cos\theta - y\sin\theta$ (infinite parallax (5.2)).
    """
    t = jnp.deg2rad(jnp.float64(angle_deg))
    x = jnp.asarray(x)
    return x, x * jnp.cos(t) - jnp.asarray(y) * jnp.sin(t)


@jax.jit
def rest_corrected(centre, mask, rest_centre, rest_mask):
    """Rest correction (§5.2, Fig 5.3c): `(centre - rest_centre, mask & rest_mask)` row by row.

    `centre`, `mask`: (F, H) from `centreline` for one camera's frames; `rest_centre`, `rest_mask`:
    (H,) for its rest frame. Subtracting the resting tube's centreline removes the camera's tilt and
    puts the fixed top at 0. Rows where either has no centre are NaN / False.
    """
    rc = rest_centre[None, :]
    rm = rest_mask[None, :]
    ok = mask & rm
    return jnp.where(ok, centre - rc, jnp.nan), ok

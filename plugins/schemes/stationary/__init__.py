"""Stationary HJ solvers and shape-from-shading.

:func:`sfs` is the public function (``hjvision.sfs``). The solvers are
:class:`~hjvision.plugins.schemes.stationary.base.StationarySolver` plugins
(``fast_marching``, ``fast_sweeping``, ``semi_lagrangian``); the equations they solve are
in :mod:`~hjvision.plugins.schemes.stationary.hamiltonians`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hjvision.errors import InputError
from hjvision.grid import Grid
from hjvision.plugin import Camera, Reflectance
from hjvision.plugins.schemes.stationary import _inputs
from hjvision.plugins.schemes.stationary.base import (
    Callback,
    StationaryProblem,
    StationarySolver,
    mask_boundary,
)


@dataclasses.dataclass
class SfSResult:
    """Depth and normals recovered from one image, and how the solver went.

    Attributes
    ----------
    depth : (H, W) ndarray
        Height toward the viewer (orthographic); NaN outside the mask.
    normals : (H, W, 3) ndarray
        Unit normals of ``depth`` (second-order differences); NaN outside the mask.
    iterations : int
        Iterations (cycles of sweeps; 1 for fast marching).
    converged : bool
        False when the iteration cap was reached before the tolerance.
    changes : ndarray
        Sup-norm change of each iteration.
    clipped : int
        Mask pixels whose intensity was brought into (0, 1] (within the tolerance).
    method : str
        Name of the solver.
    residuals : (m, 3) ndarray
        ``(iteration, max |H|, mean |H|)`` of the equation at the iterate, every
        ``residual_every``-th iteration and at the last one (:func:`equation_residual`);
        empty when ``residual_every`` is 0.
    """

    depth: np.ndarray
    normals: np.ndarray
    iterations: int
    converged: bool
    changes: np.ndarray
    clipped: int
    method: str
    residuals: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))


def equation_residual(problem: StationaryProblem, u: np.ndarray) -> tuple[float, float]:
    """(max, mean) of |H(x, grad u)| over the free nodes whose four neighbours are in
    the mask, grad u by central differences (u in the solver's variable: the height,
    or the log-depth for a perspective camera).

    A diagnostic of the iteration: it falls while the iterate approaches the solution
    and levels off at the consistency error of central differences (O(h) where u is
    smooth; O(1) at kinks and at the silhouette, hence the mean beside the max).
    """
    grid, eq = problem.grid, problem.equation
    u = np.asarray(u, dtype=np.float64)
    padded = np.pad(np.where(problem.mask, u, np.nan), 1, constant_values=np.nan)
    p = (padded[1:-1, 2:] - padded[1:-1, :-2]) / (2.0 * grid.dx)
    q = (padded[:-2, 1:-1] - padded[2:, 1:-1]) / (2.0 * grid.dy)
    nodes = problem.free & np.isfinite(p) & np.isfinite(q) & np.isfinite(u)
    if not nodes.any():
        return float("nan"), float("nan")
    p, q = np.where(nodes, p, 0.0), np.where(nodes, q, 0.0)
    if "perspective_control" in eq.forms:
        h = eq.residual(p, q, np.where(nodes, u, 0.0))
    else:
        h = eq.residual(p, q)
    h = np.abs(h[nodes])
    return float(h.max()), float(h.mean())


def _camera(camera, registry):
    from hjvision.plugins.schemes._spec import resolve

    if camera is None:
        return None
    if camera == "perspective" or (isinstance(camera, dict) and camera.get("use") ==
                                   "perspective" and not {"focal_length",
                                                          "intrinsics"} & set(camera)):
        raise InputError("perspective shape-from-shading needs the camera's focal length",
                         hint="give camera={'use': 'perspective', 'focal_length': f} (f in "
                              "pixels) or a Perspective instance")
    camera = resolve("camera", camera, Camera, {}, registry, what="camera")
    if camera.perspective:
        # compared with the default, not model_fields_set: a resolved run config sets
        # every field. A default focal length would be solved for silently, and the
        # recovered depths depend on it.
        p = camera.params
        fields = type(p).model_fields
        if (getattr(p, "intrinsics", None) is None and "focal_length" in fields
                and p.focal_length == fields["focal_length"].default):
            raise InputError(
                "perspective shape-from-shading needs the camera's focal length; this "
                f"camera has none but its default ({p.focal_length:g} pixels)",
                hint="give the perspective camera focal_length: f (in pixels), or "
                     "intrinsics (also when f is exactly the default)")
    return camera


def sfs(image, light, mask=None, *, method=None, boundary=None, camera=None,
        reflectance=None, grid=None, callback: Callback | None = None,
        intensity_tolerance=0.01, brightest: float | None = None, registry=None,
        residual_every: int = 0, **params) -> SfSResult:
    """Depth of a surface from one image (shape-from-shading).

    Orthographic camera, distant light w = (w~, w3): Lambert solves
    I sqrt(1 + |grad u|^2) + w~ . grad u - w3 = 0, the eikonal
    |grad u| = sqrt(1/I^2 - 1) for the vertical light, with u given on the boundary
    ring of the mask (Dirichlet data: what removes the concave/convex ambiguity). Other
    models (Oren-Nayar, Phong, Blinn-Phong, any plugin that implements ``radiance``)
    solve the eikonal |grad u| = tan(theta(I)) under the vertical light and the residual
    form W (I - R(grad u)) = 0 otherwise (Lax-Friedrichs sweeping only).

    Perspective camera with the point light at its optical centre and 1/r^2 fall-off:
    Lambert I W(grad v) - Q^3 exp(-2 v) = 0 for v = ln(depth), any isotropic model
    (Oren-Nayar, Phong, Blinn-Phong) g(Q / W) Q^2 exp(-2 v) = I, well posed without
    boundary data (the state-constrained solution, semi-Lagrangian scheme).

    Parameters
    ----------
    image : (H, W) array_like
        Intensities in (0, 1] inside the mask. Lambert: divided by the light intensity
        and the model's albedo here (a light vector of norm s divides the image by s).
    light : (3,) array_like or Light
        Orthographic: the direction toward the light (x right, y up, z toward the
        viewer), z > 0. Perspective: a point Light at the optical centre.
    mask : (H, W) array_like of bool, optional
        Pixels to solve (default: the whole image); its boundary ring carries the data.
    method : str, dict or StationarySolver, optional
        ``"fast_sweeping"`` (orthographic default: Godunov for the eikonal,
        Lax-Friedrichs otherwise), ``"fast_marching"`` (eikonal only),
        ``"semi_lagrangian"`` (perspective default), a spec ``{"use": name, ...}`` or a
        solver instance.
    boundary : float or (H, W) array_like, optional
        Height (orthographic) or depth (perspective) on the boundary ring of the mask:
        a constant, or an array whose values on the ring are used. Default: 0 for the
        orthographic camera, none (state constraints) for the perspective one.
    camera : Camera, dict or str, optional
        Orthographic (default) or a perspective camera with its focal length.
    reflectance : Reflectance, dict or str, optional
        The model of the surface (default Lambert with albedo 1).
    grid : Grid, optional
        Spacing and coordinates (default: the unit square, or ``Grid.pixels`` for a
        perspective camera).
    callback : callable, optional
        ``callback(iteration, u, change)`` after every iteration (u the height, or the
        depth for a perspective camera; ``change`` in the solver's variable).
    intensity_tolerance : float, optional
        Intensities in [-tol, 0] and (1, 1 + tol] are clipped to [tol, 1] and counted
        (``clipped``); beyond it an InputError is raised.
    brightest : float, optional
        Lions-Rouy-Tourin: also fix the height at the points of maximal brightness,
        the mask nodes with I >= 1 - ``brightest``, to the values of the ``boundary``
        array there (which of the solutions that share the image and the boundary
        data is meant: without them the schemes give the maximal one, Camilli-
        Siconolfi). Orthographic only.
    registry : Registry, optional
        Where method, camera and reflectance names are looked up.
    residual_every : int, optional
        Evaluate the equation's residual at every k-th iterate and the last one
        (``residuals`` of the result; 0: never).
    **params
        Parameters of the method (``tol``, ``max_iterations``, ``directions``, ...).

    Returns
    -------
    SfSResult
        ``depth``, ``normals``, ``iterations``, ``converged``, ``changes``, ``clipped``.

    Raises
    ------
    InputError
        Several images, intensities outside (0, 1] beyond the tolerance, a light with
        w3 <= 0, boundary data of the wrong shape, perspective without a focal length
        or without the light at the optical centre, a method that cannot take the
        equation.

    References
    ----------
    .. [1] J.-D. Durou, M. Falcone, M. Sagona, "Numerical methods for shape-from-shading:
       a new survey with benchmarks", Comput. Vis. Image Underst. 109(1) (2008) 22-43.
       doi:10.1016/j.cviu.2007.09.003
    .. [2] E. Rouy, A. Tourin, "A viscosity solutions approach to shape-from-shading",
       SIAM J. Numer. Anal. 29(3) (1992) 867-884.
    .. [3] S. Tozza, M. Falcone, "Analysis and approximation of some shape-from-shading
       models for non-Lambertian surfaces", J. Math. Imaging Vision 55(2) (2016) 153-178.
       doi:10.1007/s10851-016-0636-x
    .. [4] P.-L. Lions, E. Rouy, A. Tourin, "Shape-from-shading, viscosity solutions and
       edges", Numer. Math. 64 (1993) 323-353.
    .. [5] F. Camilli, A. Siconolfi, "Maximal subsolutions for a class of degenerate
       Hamilton-Jacobi problems", Indiana Univ. Math. J. 48(3) (1999) 1111-1132.
       doi:10.1512/iumj.1999.48.1678
    .. [6] E. Prados, O. Faugeras, "Shape from shading: a well-posed problem?", IEEE
       Conference on Computer Vision and Pattern Recognition (2005).
       doi:10.1109/CVPR.2005.319

    Examples
    --------
    A pyramid of slope 1 (I = 1/sqrt(2) under the vertical light) with height 0 on the
    edge of the unit square is 0.5 high at the centre (the controls of the
    semi-Lagrangian scheme include the four axes, along which the pyramid is exact):

    >>> import numpy as np
    >>> import hjvision
    >>> image = np.full((21, 21), 1 / np.sqrt(2))
    >>> result = hjvision.sfs(image, [0.0, 0.0, 1.0], method="semi_lagrangian")
    >>> round(float(result.depth[10, 10]), 6), result.converged
    (0.5, True)
    """
    from hjvision.plugins.schemes._spec import resolve

    camera = _camera(camera, registry)
    perspective = camera is not None and camera.perspective
    if method is None:
        method = "semi_lagrangian" if perspective else "fast_sweeping"
    solver = resolve("scheme", method, StationarySolver, params, registry)
    if reflectance is not None:
        reflectance = resolve("reflectance", reflectance, Reflectance, {}, registry,
                              what="reflectance")
    raw = np.asarray(image, dtype=np.float64)
    if grid is None:
        grid = Grid.pixels(raw.shape[-2:]) if perspective else Grid.from_bounds(raw.shape[-2:])
    if perspective:
        work_grid, xi, eta, scale = _inputs.perspective_setup(camera, light, grid)
    else:
        w = _inputs.light_vector(light)
        scale = float(np.linalg.norm(w))
        work_grid = grid
    I, mask, clipped = _inputs.checked_image(raw / scale, mask, intensity_tolerance)
    grid.check_array(I, "image")
    if perspective:
        equation = _inputs.perspective_equation(I, xi, eta, reflectance)
    else:
        from hjvision.plugins.cameras.orthographic import Orthographic

        equation = _inputs.orthographic_equation(I, w / scale, reflectance,
                                                 camera or Orthographic(), grid)
    if not solver.accepts(equation):
        raise InputError(f"method {solver.name!r} cannot solve the "
                         f"{type(equation).__name__} equation (it takes "
                         f"{', '.join(solver.forms)})",
                         hint="use semi_lagrangian or fast_sweeping for a perspective "
                              "camera, fast_sweeping (lax_friedrichs) or semi_lagrangian "
                              "for an oblique light")
    if perspective and boundary is None:
        fixed = np.zeros_like(mask)
        values = np.zeros(I.shape)
    else:
        fixed = mask_boundary(mask)
        values = _inputs.boundary_values(0.0 if boundary is None else boundary, I.shape)
        if brightest is not None:
            fixed = fixed | _inputs.brightest_points(I, mask, brightest, values, perspective)
        if perspective:
            with np.errstate(divide="ignore", invalid="ignore"):
                values = np.where(fixed, np.log(np.where(fixed, values, 1.0)), 0.0)
    problem = StationaryProblem(equation, work_grid, mask, fixed, values,
                                state_constraints=perspective)
    residuals = []
    user_callback = callback
    if residual_every < 0:
        raise InputError(f"residual_every is {residual_every}", hint="give k >= 0")
    if (perspective and callback is not None) or residual_every:
        def callback(k, v, change):  # the solver's variable: log-depth in perspective
            if residual_every and k % residual_every == 0:
                residuals.append((k, *equation_residual(problem, v)))
            if user_callback is not None:
                user_callback(k, np.exp(v) if perspective else v, change)

    result = solver.solve(problem, callback=callback)
    if residual_every and (not residuals or residuals[-1][0] != result.iterations):
        residuals.append((result.iterations, *equation_residual(problem, result.u)))
    if perspective:
        depth = np.exp(result.u)
        normals = camera.normals_from_depth(depth, grid)
    else:
        from hjvision.plugins.cameras.orthographic import Orthographic

        depth = result.u
        normals = (camera or Orthographic()).normals_from_depth(depth, grid)
    return SfSResult(depth, normals, result.iterations, result.converged,
                     result.changes, clipped, solver.name,
                     np.asarray(residuals, dtype=np.float64).reshape(-1, 3))

"""Command-line options of `fisheye rectify`, `fisheye export` and `fisheye targets` beyond
the SPEC ones; pipeline/cli.py adds them to its parser. Kept free of heavy imports because the
parser is built for every subcommand."""


def add_rectify_options(parser):
    view = parser.add_argument_group("view (degrees, in the fisheye camera frame)")
    view.add_argument("--direction", nargs=2, type=float, default=(0.0, 0.0),
                      metavar=("AZIMUTH", "ELEVATION"),
                      help="viewing direction: azimuth towards the right (+x), elevation "
                           "towards up (+y); 0 0 is the optical axis [0 0]")
    view.add_argument("--roll", type=float, default=0.0, metavar="DEG",
                      help="turn the view about its axis, counter-clockwise [0]")
    view.add_argument("--rotation-gon", nargs=3, type=float, metavar=("OMEGA", "PHI", "KAPPA"),
                      help="instead of --direction/--roll: R (camera <- view) as omega, phi, "
                           "kappa in gon (SPEC section 1)")
    view.add_argument("--fov", type=float, default=90.0, metavar="DEG",
                      help="perspective: horizontal field of view [90]")
    view.add_argument("--size", nargs=2, type=int, metavar=("W", "H"),
                      help="output size in px [perspective: square, the fisheye's resolution "
                           "on its axis; panoramas: from --px-per-deg]")
    view.add_argument("--azimuth-range", nargs=2, type=float, default=(-90.0, 90.0),
                      metavar=("FROM", "TO"), help="panoramas: azimuth range [-90 90]")
    view.add_argument("--elevation-range", nargs=2, type=float, metavar=("FROM", "TO"),
                      help="panoramas: elevation range [cylindrical -60 60, "
                           "equirectangular -90 90]")
    view.add_argument("--px-per-deg", type=float, metavar="PX",
                      help="panoramas: resolution [the fisheye's on its axis]")
    out = parser.add_argument_group("output")
    out.add_argument("--interpolation", choices=("linear", "cubic", "lanczos"), default="linear",
                     help="cv2.remap interpolation [linear]")
    out.add_argument("--transparent", action="store_true",
                     help="alpha channel, transparent where no source pixel (PNG/TIFF)")
    out.add_argument("--jobs", type=int, default=0, metavar="N",
                     help="images rectified in parallel [0: one per core; capped at the cores]")
    out.add_argument("--memory-gb", type=float, default=0.0, metavar="GB",
                     help="memory the views may use; a larger view is refused with its "
                     "estimate [0: what is available]")


def add_export_options(parser):
    parser.add_argument("--max-incidence-deg", type=float, metavar="DEG",
                        help="fit over rays up to this incidence angle [the calibrated field: "
                             "results max_incidence_deg, else the sensor's]")
    parser.add_argument("--tolerance-px", type=float, default=1.0, metavar="PX",
                        help="refuse a fit whose largest error exceeds this [1.0]")


def add_targets_options(parser):
    parser.add_argument("--dpi", type=float, default=300.0, help="PNG resolution [300]")
    parser.add_argument("--page", default="A4",
                        help="A4, A3, A2, letter (either orientation, the one that fits more) "
                             "or WxH in mm, e.g. 500x700 [A4]")
    parser.add_argument("--count", type=int, default=20, metavar="N",
                        help="coded ids 0..N-1, unless input.reference or --ids is given [20]")
    parser.add_argument("--ids", metavar="LIST",
                        help="ids to print, e.g. 0-9,15,20-23 (overrides input.reference)")

"""Every numerical tolerance the tests use, in one place, each with its reason."""

#: fuzzylite's .fld files hold 9 decimals computed by its C++ engine; issue 4 asks for
#: agreement within 1e-5 of each output's range.
FUZZYLITE_REL_TOL = 1e-5

#: MATLAB's documented tipper outputs are printed with 4 decimals.
MATLAB_TIPPER_ABS_TOL = 1e-4

#: Agreement with scikit-fuzzy on the default rule base, as a fraction of the output range.
SKFUZZY_REL_TOL = 1e-3

#: Hand-computed membership, norm and defuzzifier values are exact up to float rounding
#: (and 10 digits where the expected value is written as a decimal).
FUZZY_EXACT_TOL = 1e-9

#: The exact centroid shortcut (tabulated inclusion-exclusion) against the plain sampled
#: aggregation, and the plain-Python single-point path against the array path: the same
#: arithmetic in another order, so agreement to rounding.
FUZZY_PATHS_TOL = 1e-12

#: A system read back from the file it was written to is equal as a model; its outputs
#: agree to rounding.
FUZZY_ROUNDTRIP_TOL = 1e-12

#: fuzzylite references whose output range is empty (``range: 0 0``, Takagi-Sugeno
#: outputs never sample it) are compared as absolute errors against this.
FUZZYLITE_ABS_TOL_EMPTY_RANGE = 1e-5

#: codegen's report.json rounds every error to 6 decimals (stable across platforms), so a
#: figure recomputed by brute force agrees to this.
CODEGEN_REPORT_ROUNDING = 1e-6

#: MATLAB's tipper values through quantised tables: the input codes move the point by up to
#: half a code (10 / 510 of the range), worth up to this much tip on the steepest slope.
CODEGEN_TIPPER_INPUT_QUANTISATION = 0.05

# -- vision (issue 3) ------------------------------------------------------------------------

#: Centre of a synthetic disk: the centre of gravity of a rasterised disk lies within a
#: fraction of a pixel of the true centre; the mean filter and the rim fit add no more.
VISION_DISK_CENTRE_PX = 0.75

#: Radius of a synthetic disk from the rim fit: the rasterised outline lies within half a
#: pixel of the true circle, plus the mean filter's rounding of the outline.
VISION_DISK_RADIUS_PX = 1.5

#: Floors on the shared tennis photos, measured in issue 3 with the fitted ball model
#: (vision/data/ball_model.json): PaperDetector recall 87.2 % (164 of 188), false
#: positives 4.8 %, median centre error 2.7 px; FastDetector 87.2 %, 4.3 %.  A change
#: that loses three photos fails.  The floors on the held-out estimate of the same
#: fitting procedure (vision.crossval.cross_validate_ball_model, 5 folds x 4 splits:
#: 87.6 % and 6.3 %) are the issue's targets themselves.
VISION_PHOTOS_MIN_RECALL = 0.857
VISION_PHOTOS_MAX_FALSE_POSITIVES = 0.10
VISION_HELD_OUT_MIN_RECALL = 0.85
VISION_HELD_OUT_MAX_FALSE_POSITIVES = 0.10
#: A refit on the same photos reproduces the shipped model's weights (the stages are
#: deterministic; the tolerance covers floating-point summation order across machines).
VISION_MODEL_REFIT_RTOL = 1e-6
VISION_PHOTOS_MAX_MEDIAN_CENTRE_ERROR_PX = 4.0

#: Issue 3: FastDetector's recall on the photos within 2 points of PaperDetector's.
VISION_FAST_RECALL_GAP = 0.02

#: Shared video, measured in issue 3: 98.2 % of the ball-in-view frames (both detectors),
#: no detection in the hand-marked ball-free stretches.
VISION_VIDEO_MIN_IN_VIEW = 0.97
VISION_VIDEO_MAX_BALL_FREE = 0.02

#: fuzzy.from_skfuzzy against scikit-fuzzy's compute() (issue 19), as a fraction of the
#: output range: piecewise-linear terms with vertices on the universe samples, and the
#: output integrated by scikit-fuzzy's own arithmetic, so agreement to rounding.
SKFUZZY_IMPORT_REL_TOL = 1e-12

#: The same with Gaussian inputs sampled every 0.1 (sigma 2): scikit-fuzzy interpolates
#: them linearly, at most h^2 / (8 sigma^2) = 3.1e-4 off in membership, fuzzytrack
#: evaluates the Gaussian; the measured output difference is below this fraction.
SKFUZZY_GAUSS_INTERP_TOL = 1e-3

#: Resolution of the dense grid on which the default rule base is compared with
#: scikit-fuzzy (pixels between grid points, both inputs; 129 x 97 points).
SKFUZZY_GRID_STEP_PX = 5.0

#: The fuzzy controller is continuous: one pixel across a crisp threshold moves a wheel
#: rate by less than this (the steepest slope of the default rule base is about
#: 0.25 / 32 px).
FUZZY_CONTINUITY_PER_PX = 0.01

#: The default rule base as a 17 x 17 bilinear table over the firmware's input codes
#: (x_offset_px in 2.5 px int8 codes, box_size_px in 1 px uint8 codes clipped at 255):
#: largest interpolation error as a fraction of the output range (codegen's budget is 1 %).
DEFAULT_RULES_BILINEAR_REL_TOL = 0.009

#: The default rule base's 17 x 17 firmware tables as codegen fits them (minimax, Q7
#: outputs), over every input code pair: largest error as a fraction of the output range,
#: the 1 % budget of issue 4 / the codegen report (firmware/generated/report.json).
DEFAULT_RULES_TABLE_MAX_ERROR = 0.01

# -- experiments (issue 14) ------------------------------------------------------------------

#: The batched simulator against the python-control reference on the named scenarios: the
#: same arithmetic in the same order, so positions agree to rounding (issue 14 asks 1e-9 m;
#: measured: bit-identical on every named scenario and controller).
BATCH_VS_REFERENCE_M = 1e-9
#: Commanded rates of the two simulators (same controller arithmetic; the fuzzy engine's
#: array path may differ from its scalar path in the last bit).
BATCH_VS_REFERENCE_RATE = 1e-12

#: Real-log metrics on hand-made logs: the known answers are sums of a few exact decimals,
#: equal up to float rounding.
REAL_LOG_METRIC_TOL = 1e-9

# Firmware in the loop (tests/fuzzytrack/sim/test_firmware_loop.py): a robot that "holds still"
# in front of a ball at the stop distance moves its axle by less than this (m) and turns by
# less than FIRMWARE_LOOP_HOLD_RAD once the first (ball-not-yet-seen) frame is past; camera
# noise of 2 px around the stop zone makes the chip nudge a few 0.5 mm steps either way.
FIRMWARE_LOOP_HOLD_M = 0.01
FIRMWARE_LOOP_HOLD_RAD = 0.02

# The gpsim loop against the host-firmware loop (tests/fuzzytrack/sim/test_gpsim_loop.py),
# same scenario and seed: steps made within one camera frame differ by at most this per
# wheel (an edge landing either side of a frame boundary: the two builds' tick phases)...
GPSIM_LOOP_FRAME_STEPS = 1
# ... except in the frames around a reversal of a wheel's target (the controller's sign
# flips for a frame), where the hex, starting each ramp one 2 ms ramp tick later, slows
# down a code later for a frame: measured 2 steps in one frame (static_right, seed 5,
# frame 66, right wheel, with the tuned tables of 17 Dec 2026, both the per-chunk and the
# scheduled gpsim loop).
GPSIM_LOOP_REVERSAL_FRAME_STEPS = 2
# ... and the running counts by at most this (measured: 4 on this test's 3 s scenario, 6 on
# static_off_centre cut to 3 s; they wander, not drift: the hex starts each ramp one 2 ms
# ramp tick later, see README "Firmware in the loop").
GPSIM_LOOP_TOTAL_STEPS = 8

# The tracking loop against the hex in gpsim (tests/fuzzytrack/robot/test_track.py): a status
# reply needs about 11 ms of simulated line time (the command byte, the chip's update, 9 bytes
# at 9600 baud), at most two of the virtual robot's 20 ms steps; with two busy loops beside
# the suite (load ~13 on 2 cores) gpsim ran at 0.18-0.25x real time (a 20 ms step took 45-160
# ms of wall time), so a reply took up to ~0.3 s, at the link's default 0.32 s. Ten times the
# default: late is fine, lost is a failure.
GPSIM_TRACK_ACK_TIMEOUT_S = 3.2

#: The rate-limited describing function is closed-form per piece: against the relay,
#: dead-zone relay and fully rate-limited closed forms it agrees to rounding.
DF_CLOSED_FORM_TOL = 1e-9

#: Against a brute-force time-domain rate limiter (20,000 samples per period, the last of
#: 30 periods): the sampled switching instants are off by up to half a sample.
DF_TIME_DOMAIN_TOL = 2e-3

#: A 0.25 px staircase standing in for python-control's saturation: the steps' own error.
DF_STAIRCASE_TOL = 2e-3

#: Issue 15's target: the predicted limit-cycle amplitude within 25 % of the simulated one.
DF_AMPLITUDE_TARGET = 0.25

# The minimax fit's separable normal equations (codegen.fit._NormalEquations) against the
# sparse reference solve, node values in output code units (measured ~1e-13: rounding of
# a different summation order; the integer nodes came out identical on every case tried).
FIT_NORMAL_EQUATIONS_TOL = 1e-9

"""Simulator node: integrates the tongue-jaw-hyoid-larynx model and publishes its state.

A dedicated thread (not a ROS timer per step) advances :class:`vocaltract.physics.model.Model` in
chunks of one publish period (``model.advance`` with the held lambda: a zero-order hold on
the integrator's step grid), waits until the chunk's end is due on the wall clock
(``real_time_factor``; 0 = as fast as possible) and then hands the state to a publisher
thread, which publishes it while the next chunk is integrated (in order, none dropped; in a
free run it takes the states in batches: :mod:`.loop`), stamped with the simulation time at
the end of the chunk:

- ``/clock`` (rosgraph_msgs/Clock), once per publish period;
- ``articulator_state``, ``mesh_state``, ``muscle_state`` (vocaltract_msgs) every publish
  period;
- ``markers`` (visualization_msgs/MarkerArray, frame ``vocaltract``) every marker period;
- ``diagnostics`` (diagnostic_msgs/DiagnosticArray) about every second of wall time, and a
  log line every 5 s.

Inputs (both held between messages: a zero-order hold, applied from the start of the next
chunk, i.e. on the step grid; the message stamp is not used, except with
``command_timing:=stamp``, below). Paced, a chunk reads its input as late as it can still be
ready on time (the 99th percentile of its recent compute times plus a margin before it is due,
``input_lead_ms`` in ``diagnostics``), so a message is in the state published at most one
publish period plus that lead after it arrives:

- ``commands`` (vocaltract_msgs/Commands): six commands [SD units] and cocontraction
  [fraction], mapped to lambda through the command basis (:mod:`vocaltract.control.commands`, file
  ``basis_file``; default ``data/commands/command_basis_cocontraction.yaml``):
  ``lambda = basis.to_lambda(a)``. A message is rejected if a value is not finite, if a
  command lies outside [-MAX_COMMAND_SD, MAX_COMMAND_SD] (6 SD), if cocontraction lies
  outside [0, 1] or if the resulting lambda is outside the lambda bounds below. Without a
  readable basis file the node still runs on raw lambda; it says so at start (warning) and
  rejects every Commands message (throttled warning).
- ``lambda`` (vocaltract_msgs/Lambda): one threshold length per macro-fibre. It overrides
  the commands while it is being received: once a Lambda message has been accepted, raw
  lambda stays in force until none has been accepted for ``lambda_timeout_s`` seconds of
  wall time (0 = no time-out), then the last Commands message is in force again (if one
  was ever accepted; otherwise the last raw lambda stays). A message is rejected if its
  fibre names are not the model's fibres, each once (any order), if the lengths differ,
  if a value is not finite or if a value lies outside the accepted range: at most
  LAMBDA_MAX_RATIO x the fibre's rest length (slack up to twice its rest length) and at least
  LAMBDA_SATURATED_RATIO x its rest length minus its saturating activation ln(1 + f_max /
  rho) / c (below that the force is f_max at every length down to half the rest length;
  short fibres need negative lambdas to reach f_max). The lambdas the commands give are
  clipped into that range instead (at rest, the force of a fibre between 0.5 and 2 rest
  lengths is the same as on the range's edge).

With ``command_timing:=stamp`` a Commands message applies from its stamp (simulation time)
instead: it is queued, and applies to every step that starts at or after its stamp, also
within a chunk, until the next one's stamp. A message that arrives after its stamp applies
from the start of the next chunk and is counted as late (``commands_late``). With a
commander that publishes ahead (its ``lead_s``), the input is then the trajectory sampled on
the commander's grid whatever the load on the machine, as long as the samples arrive before
they are due. ``command_wait_s`` > 0 makes sure they do: once a stamped command has been
received, a chunk starts only when a command stamped at or after its last step has arrived,
or after waiting that long (wall time; counted in ``command_wait_timeouts``). Use it with a
commander publishing ahead by more than a publish period (its ``lead_s``); it then runs in
lock-step with the simulation however the load delays it.

Bursts and floods: the commands subscription is reliable and keeps all (every message that
reaches the node is taken, validated and counted in ``commands_accepted`` /
``commands_rejected``; a keep-last publisher, such as the commander, may still overwrite
samples the node has not received yet when the node falls its history depth behind). It is
a raw subscription whose callback takes every message waiting
at once (a burst from a commander publishing ahead, a flood): their bytes are decoded and
validated together (:class:`~.inputs.CommandsDecoder`, numpy), and with ``command_timing``
arrival only the last accepted one is mapped to lambda and held (the zero-order hold would
keep only it); with ``stamp`` each accepted one is queued. After such a batch the node's
executor rests until 2 ms after the callback began (``COMMANDS_HOLD_OFF_S`` of :mod:`.node`)
before it takes more, so that a flood costs the simulation thread about one executor
wake-up's worth of the interpreter lock per 2 ms instead of one per message
(``bench_flood`` measures a 10-20 kHz flood). A batch with rejected messages gives one
throttled warning: the first one's reason and how many of the batch were rejected.

Every rejection is a throttled warning and the previous input stays in force. Before the
first accepted message (and after a reset) the input is the start configuration's lambda:
``start_configuration`` = ``rest`` (the rest geometry, lambda = rest lengths +
``initial_lambda_offset_m``) or ``neutral`` (the static equilibrium at the basis mean
lambda, with that lambda; needs the basis). ``muscle_state.lambda_m`` echoes the lambda
applied during the chunk that ends at its stamp.

Time: simulation time starts at 0 when the node starts and never jumps back. ``~/reset``
(std_srvs/Trigger) puts the model back in the start configuration with its lambda and
forgets the held commands and raw lambda (the next message of either is the input again);
the simulation time continues from where it was (so use_sim_time nodes see no clock jump); the
rest state is published at once with the current stamp. ``~/reset_to_state``
(vocaltract_msgs/ResetToState) continues instead from a given state: an ArticulatorState and
a MeshState as the node publishes them (a recorded or fitted state can be sent back as is),
with the muscle forces at their static values for the input in force, which stays; a
malformed or inconsistent state is refused with the reason and changes nothing.
``~/pause`` and ``~/resume``
(std_srvs/Trigger) stop and restart the integration (and ``/clock``); with
``start_paused`` the node waits for ``~/resume`` before publishing anything (bringup uses
it so that the recorder is subscribed before the first state).

Divergence: if a chunk raises :class:`vocaltract.errors.DivergenceError`, the node logs an
error with a summary of the last good state, resets to the start configuration as
``~/reset`` does, keeps running and counts it in the diagnostics.

Run::

    simulator --ros-args --params-file config/simulator.yaml

The node is split by responsibility: :mod:`.node` (the Node: parameters, subscriptions,
services, publishers, diagnostics), :mod:`.inputs` (validation, the held input, the queue of
stamped commands), :mod:`.loop` (the stepping and pacing thread and the publisher thread),
:mod:`.messages` (serialised state and marker templates, diagnostics).
"""

import sys

from vocaltract_ros.simulator.inputs import SOURCE_COMMANDS, SOURCE_LAMBDA, SOURCE_START
from vocaltract_ros.simulator.node import Simulator, SimulatorError
from vocaltract_ros.spin import spin_node

__all__ = ['SOURCE_COMMANDS', 'SOURCE_LAMBDA', 'SOURCE_START', 'Simulator', 'SimulatorError',
           'main']


def main(args=None):
    """Run the simulator until SIGINT/SIGTERM; returns the exit status (1: cannot start)."""
    return spin_node(Simulator, args)


if __name__ == '__main__':
    sys.exit(main())

<?xml version="1.0"?>
<!--
  covctl MAVLink 2 dialect: common.xml plus the few messages no standard
  message carries (Algorithm 1 parameter vectors and per-step telemetry).
  Message ids 47000-47009 are reserved for this dialect (free in pymavlink
  2.4.50's all.xml; see protocol/README.md).  Positions and headings in these
  messages are in the robots' East-North frame (x East, y North, heading
  counter-clockwise from East) as the firmware holds them: Q16.16 integers,
  exactly the values the node's Algorithm 1 core saw.  Only the standard
  messages are NED.
-->
<mavlink>
  <include>common.xml</include>
  <dialect>0</dialect>
  <enums>
    <enum name="COVCTL_NODE_FLAGS" bitmask="true">
      <description>State of a covctl node (COVCTL_STEP.node_flags).</description>
      <entry value="1" name="COVCTL_NODE_ARMED"><description>Coverage running and wheels enabled.</description></entry>
      <entry value="2" name="COVCTL_NODE_LOCKSTEP"><description>Node time is the harness's simulated time.</description></entry>
      <entry value="4" name="COVCTL_NODE_POSE_STALE"><description>No valid pose within the pose timeout: no step, wheels stopped.</description></entry>
      <entry value="8" name="COVCTL_NODE_PHI_STALE"><description>No valid phi within the phi timeout: no step.</description></entry>
      <entry value="16" name="COVCTL_NODE_KEY_LOADED"><description>A signing key is loaded: commands must be signed.</description></entry>
      <entry value="32" name="COVCTL_NODE_IN_DEAD_ZONE"><description>Within the dead zone of the waypoint: wheels stopped.</description></entry>
      <entry value="64" name="COVCTL_NODE_OVERRIDE"><description>Waypoint set by the ground station (SET_POSITION_TARGET_LOCAL_NED), coverage step still runs.</description></entry>
      <entry value="128" name="COVCTL_NODE_FC_FAULT"><description>Quad-rotor: the flight controller reported a non-zero status, or no FC_STATE_ATT within the timeout.</description></entry>
    </enum>
    <enum name="COVCTL_NB_FLAGS" bitmask="true">
      <description>Per-neighbour flags of COVCTL_STEP_NB.</description>
      <entry value="1" name="COVCTL_NB_AHAT_USED"><description>The neighbour's a-hat was given to the step (has_ahat = 1).</description></entry>
      <entry value="2" name="COVCTL_NB_VORONOI"><description>The step found it a Voronoi neighbour.</description></entry>
      <entry value="4" name="COVCTL_NB_AHAT_MIXED"><description>The a-hat used holds entries of more than one epoch (a frame was lost).</description></entry>
    </enum>
  </enums>
  <messages>
    <message id="47000" name="COVCTL_AHAT">
      <description>A robot's Algorithm 1 parameter vector a-hat: broadcast to neighbours (radio link) and reported after every step.  Sent by the robot that owns it (system id = robot id).</description>
      <field type="uint32_t" name="step">cov_state steps when this a-hat was formed (0: the initial a_min).</field>
      <field type="uint8_t" name="epoch">step mod 256: the epoch the IR frames of this vector carry.</field>
      <field type="uint8_t" name="m">Valid entries in a_hat (1..16).</field>
      <field type="int32_t[16]" name="a_hat">a-hat, Q16.16 thesis units; entries from m on are 0.</field>
    </message>
    <message id="47001" name="COVCTL_STEP">
      <description>One Algorithm 1 step of a node: its inputs as decoded and its outputs, enough for the float reference to re-run the step (neighbours follow in COVCTL_STEP_NB, their a-hats in COVCTL_NB_AHAT, the new a-hat in COVCTL_AHAT).  East-North frame, Q16.16 m.</description>
      <field type="uint64_t" name="time_usec" units="us">Node time of the step (simulated time in lockstep).</field>
      <field type="uint32_t" name="step">cov_state steps after this step.</field>
      <field type="int32_t" name="pos_x">Own position East as given to cov_step, Q16.16 m.</field>
      <field type="int32_t" name="pos_y">Own position North as given to cov_step, Q16.16 m.</field>
      <field type="int32_t" name="heading">Own heading (counter-clockwise from East) used to place the neighbours, Q16.16 rad in [-pi, pi).</field>
      <field type="int32_t" name="phi">Measured phi given to cov_step, Q16.16.</field>
      <field type="int32_t" name="waypoint_x">Waypoint East, Q16.16 m.</field>
      <field type="int32_t" name="waypoint_y">Waypoint North, Q16.16 m.</field>
      <field type="int32_t" name="centroid_x">Estimated centroid East, Q16.16 m.</field>
      <field type="int32_t" name="centroid_y">Estimated centroid North, Q16.16 m.</field>
      <field type="int64_t" name="mass">Estimated mass M of the cell, Q32 phi m^2.</field>
      <field type="int64_t" name="cell_area">Area of the Voronoi cell, Q32 m^2.</field>
      <field type="uint32_t" name="grid_squares">Grid squares summed.</field>
      <field type="int32_t" name="pitch_used">Grid pitch the sums used, Q16.16 m.</field>
      <field type="uint32_t" name="cov_flags">cov_output_t.flags (COV_FLAG_* of covctl/coverage.h).</field>
      <field type="int32_t" name="nu">Gain normalisation factor, Q16.16.</field>
      <field type="uint32_t" name="sat_step">Saturation events in this step.</field>
      <field type="uint32_t" name="sat_total">Saturation events since the state was initialised.</field>
      <field type="uint32_t" name="bad_radio">Radio frames rejected since boot (bad CRC, length, field, signature).</field>
      <field type="uint32_t" name="bad_can">CAN frames rejected since boot (transport CRC, length, field).</field>
      <field type="uint8_t" name="rc">cov_step return code (0 = COV_OK).</field>
      <field type="uint8_t" name="n_nb">Neighbours given to cov_step.</field>
      <field type="uint8_t" name="n_voronoi">Voronoi neighbours among them.</field>
      <field type="uint8_t" name="epoch">Epoch of the a-hat after the step (step mod 256).</field>
      <field type="uint8_t" name="node_flags" enum="COVCTL_NODE_FLAGS" display="bitmask">Node state.</field>
    </message>
    <message id="47002" name="COVCTL_STEP_NB">
      <description>Neighbours given to one Algorithm 1 step, up to 8 per message, in the order cov_step saw them.</description>
      <field type="uint32_t" name="step">COVCTL_STEP.step this belongs to.</field>
      <field type="uint8_t" name="first">Index of the first neighbour in this message.</field>
      <field type="uint8_t" name="count">Valid entries (0..8).</field>
      <field type="uint8_t" name="total">Neighbours in the step (COVCTL_STEP.n_nb).</field>
      <field type="uint8_t[8]" name="id">Neighbour's robot id (IR sender).</field>
      <field type="int32_t[8]" name="x">Neighbour position East as given to cov_step, Q16.16 m.</field>
      <field type="int32_t[8]" name="y">Neighbour position North as given to cov_step, Q16.16 m.</field>
      <field type="uint16_t[8]" name="range_mm" units="mm">Range as decoded from the IR ring.</field>
      <field type="int16_t[8]" name="bearing">Bearing as decoded from the IR ring, 2 pi / 65536 rad, counter-clockwise from the robot's heading.</field>
      <field type="uint8_t[8]" name="epoch">Newest epoch among the entries of the a-hat used.</field>
      <field type="uint16_t[8]" name="mask">Bit k set: a-hat entry k is of that newest epoch.</field>
      <field type="uint8_t[8]" name="flags" enum="COVCTL_NB_FLAGS" display="bitmask">Per-neighbour flags.</field>
    </message>
    <message id="47003" name="COVCTL_NB_AHAT">
      <description>The a-hat of one neighbour exactly as one step used it (sent for every neighbour with COVCTL_NB_AHAT_USED).</description>
      <field type="uint32_t" name="step">COVCTL_STEP.step this belongs to.</field>
      <field type="uint8_t" name="id">Neighbour's robot id.</field>
      <field type="uint8_t" name="epoch">Newest epoch among the entries.</field>
      <field type="uint16_t" name="mask">Bit k set: entry k is of that newest epoch.</field>
      <field type="uint8_t" name="m">Valid entries.</field>
      <field type="int32_t[16]" name="a_hat">a-hat used, Q16.16.</field>
    </message>
    <message id="47004" name="COVCTL_LINK_STATS">
      <description>A node's link counters since boot: every frame it rejected, by cause.</description>
      <field type="uint64_t" name="time_usec" units="us">Node time.</field>
      <field type="uint32_t" name="radio_rx">MAVLink messages accepted.</field>
      <field type="uint32_t" name="radio_bad_crc">MAVLink frames with a bad CRC or length (after resynchronisation).</field>
      <field type="uint32_t" name="radio_bad_field">MAVLink messages with a field out of bounds (not acted on).</field>
      <field type="uint32_t" name="radio_unsigned">Unsigned command messages rejected.</field>
      <field type="uint32_t" name="radio_bad_sig">Command messages with a wrong signature rejected.</field>
      <field type="uint32_t" name="radio_replay">Command messages with a replayed or stale signing timestamp rejected.</field>
      <field type="uint32_t" name="radio_ignored">Valid messages not for this node or not handled.</field>
      <field type="uint32_t" name="can_rx">CAN frames accepted.</field>
      <field type="uint32_t" name="can_bad_frame">CAN transport frames with a bad CRC, length or header (after resynchronisation).</field>
      <field type="uint32_t" name="can_bad_field">CAN frames with a field out of bounds or a wrong length (not acted on).</field>
      <field type="uint32_t" name="can_unknown">CAN frames with an id this node does not handle.</field>
      <field type="uint32_t" name="tx_dropped">Outgoing frames dropped (link full).</field>
      <field type="uint32_t" name="storage_errors">Non-volatile storage read/write failures.</field>
    </message>
    <message id="47005" name="COVCTL_NB_POSE">
      <description>Another quad-rotor's pose (its Vicon pose, relayed by the harness or the ground station to every robot it may concern).  No standard message carries x, y, z and yaw of another system: LOCAL_POSITION_NED has no yaw and ATT_POS_MOCAP no system field.  East-North-Up frame, Q16.16.</description>
      <field type="uint64_t" name="time_usec" units="us">Time of the pose measurement (simulated time in lockstep).</field>
      <field type="int32_t" name="x">East, Q16.16 m.</field>
      <field type="int32_t" name="y">North, Q16.16 m.</field>
      <field type="int32_t" name="z">Up (height), Q16.16 m.</field>
      <field type="int32_t" name="psi">Yaw counter-clockwise from East, Q16.16 rad in [-pi, pi].</field>
      <field type="uint8_t" name="id">Robot id (system id) the pose belongs to, 1..250.</field>
    </message>
    <message id="47006" name="COVCTL_CAM_STEP">
      <description>One Algorithm 2 step of a quad-rotor node (cam_step): its inputs as decoded (own pose, the neighbours' poses in the order the step saw them) and its outputs, enough for the float reference to re-run the step.  East-North-Up frame; poses Q16.16 m and rad; gradient Q31.32 in prior units.</description>
      <field type="uint64_t" name="time_usec" units="us">Node time of the step (simulated time in lockstep).</field>
      <field type="int64_t[4]" name="grad">dH~/dp: x, y, z (prior units, m), psi (m^2), Q31.32.</field>
      <field type="uint32_t" name="step">cam_state steps after this step.</field>
      <field type="int32_t[4]" name="pose">Own pose given to cam_step: x, y, z, psi, Q16.16.</field>
      <field type="int32_t[4]" name="waypoint">Waypoint: x, y, z, psi, Q16.16.</field>
      <field type="int32_t" name="gain_used">Gain k applied this step, Q16.16.</field>
      <field type="int32_t" name="step_len">Translational step length, Q16.16 m.</field>
      <field type="uint32_t" name="cam_flags">cam_output_t.flags (CAM_FLAG_* of covctl/camera.h).</field>
      <field type="uint32_t" name="sat_step">Saturation events in this step.</field>
      <field type="uint32_t" name="bad_radio">Radio frames rejected since boot (bad CRC, length, field, signature).</field>
      <field type="uint32_t" name="bad_can">CAN frames rejected since boot (transport CRC, length, field).</field>
      <field type="int32_t[8]" name="nb_x">Neighbour East, Q16.16 m.</field>
      <field type="int32_t[8]" name="nb_y">Neighbour North, Q16.16 m.</field>
      <field type="int32_t[8]" name="nb_z">Neighbour height, Q16.16 m.</field>
      <field type="int32_t[8]" name="nb_psi">Neighbour yaw, Q16.16 rad.</field>
      <field type="uint8_t[8]" name="nb_id">Neighbour robot ids.</field>
      <field type="uint8_t" name="n_nb">Neighbours given to cam_step (0..8).</field>
      <field type="uint8_t" name="rc">cam_step return code (0 = CAM_OK).</field>
      <field type="uint8_t" name="node_flags" enum="COVCTL_NODE_FLAGS" display="bitmask">Node state.</field>
      <field type="uint8_t" name="fc_status">Last FC_STATE_ATT.status from the flight controller (255: none received).</field>
    </message>
  </messages>
</mavlink>

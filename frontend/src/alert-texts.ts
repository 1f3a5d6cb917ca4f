// What each alert a mower can raise means, in words an operator acts on. One entry per code the onboard agent
// raises (onboard_agent.agent.alert_codes(); tests/onboard_agent/test_alert_texts.py keeps the two in step).

export interface AlertText {
  /** A few words for the banner. */
  title: string;
  /** What happened and what to do, as a sentence. */
  text: string;
}

export const ALERT_TEXTS: Record<string, AlertText> = {
  emergency_stop: {
    title: "Emergency stop",
    text: "The emergency stop was pressed: the mower is halted and stays so until an operator resets the stop.",
  },
  outside_field: {
    title: "Left the field",
    text: "The mower is outside its field and has stopped; check where it is, then resume the mission.",
  },
  link_lost: {
    title: "Link lost",
    text: "The mower lost its connection to the control station and has stopped; resume the mission once it is back online.",
  },
  drive_fault: {
    title: "Drive fault",
    text: "A wheel or steering drive reports a fault and the mower has stopped; check the drives, then resume the mission.",
  },
  loop_overrun: {
    title: "Controller late",
    text: "The mower's control computer fell behind, so the mower stopped for safety; it goes on by itself when it keeps up again.",
  },
  fix_lost: {
    title: "RTK fix lost",
    text: "The mower no longer has an exact GPS-RTK position and has stopped; it goes on by itself when the fix is back.",
  },
  obstacle: {
    title: "Obstacle",
    text: "Something is in the mower's way and it has stopped; it goes on by itself when the way is clear.",
  },
  off_path: {
    title: "Off its path",
    text: "The mower drifted too far from its planned path and has stopped; check what pushed it off, then resume the mission once it is back on its line.",
  },
  radar_stale: {
    title: "Obstacle sensor silent",
    text: "The obstacle sensor stopped reporting, so the mower cannot see ahead and has stopped; it goes on when the sensor reports again.",
  },
  obstacle_near: {
    title: "Obstacle close",
    text: "Something is close to the mower's path; it drives slowly until it is past.",
  },
  low_fuel: {
    title: "Low fuel",
    text: "The fuel tank is running low: refuel the mower soon.",
  },
  fuel_empty: {
    title: "Fuel empty",
    text: "The fuel tank is empty: the engine has stopped, the blades cannot run and the mower is on its battery; refuel it.",
  },
  low_battery: {
    title: "Low battery",
    text: "The battery is getting low: have it charged or keep the engine running.",
  },
  critical_battery: {
    title: "Battery critical",
    text: "The battery is almost flat and the mower will soon lose power: bring it in and charge it now.",
  },
  generator_fault: {
    title: "Generator fault",
    text: "The engine runs but the generator gives no power: the mower is on its battery alone; have the generator checked.",
  },
  battery_only: {
    title: "On battery only",
    text: "The mower is running on its battery alone (the engine or generator is off) and will stop when the battery is flat.",
  },
};

/** The text of an alert code; a code this UI does not know yet is shown as it is, readably. */
export function alertText(code: string): AlertText {
  const known = ALERT_TEXTS[code];
  if (known) return known;
  const words = code.replace(/_/g, " ");
  return { title: words.charAt(0).toUpperCase() + words.slice(1), text: `The mower reports “${words}”.` };
}

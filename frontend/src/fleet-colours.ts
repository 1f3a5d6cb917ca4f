// One colour per region of a fleet plan (by its position across the field), the same on the map, in the
// plan's figures and on the fleet mission's card. Dark enough for white text and for a 2 px line on the
// grid; none is the plan layer's swath green or the mowed-area green.

export const FLEET_COLOURS = ["#1d4ed8", "#c2410c", "#7e22ce", "#0f766e", "#be185d", "#854d0e", "#4d7c0f", "#334155"];

const NAMES = ["blue", "orange", "purple", "teal", "pink", "brown", "olive", "slate"];

export function fleetColour(position: number): string {
  return FLEET_COLOURS[position % FLEET_COLOURS.length]!;
}

/** The colour's name, for a screen reader and a tooltip ("the blue region"). */
export function fleetColourName(position: number): string {
  return NAMES[position % NAMES.length]!;
}

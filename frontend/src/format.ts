// How numbers are shown to operators.

const nf0 = new Intl.NumberFormat("en-US", { maximumFractionDigits: 0 });
const nf1 = new Intl.NumberFormat("en-US", { maximumFractionDigits: 1, minimumFractionDigits: 1 });
const nf2 = new Intl.NumberFormat("en-US", { maximumFractionDigits: 2, minimumFractionDigits: 2 });

/** "3.42 ha (34 217 m²)" above 0.1 ha, else "850 m²". */
export function formatArea(m2: number): string {
  if (m2 >= 1000) return `${nf2.format(m2 / 10_000)} ha (${nf0.format(m2)} m²)`;
  return `${nf0.format(m2)} m²`;
}

export function formatLength(m: number): string {
  return m >= 1000 ? `${nf2.format(m / 1000)} km` : `${nf0.format(m)} m`;
}

export function formatDuration(s: number): string {
  if (!Number.isFinite(s)) return "–";
  const total = Math.round(s);
  const hours = Math.floor(total / 3600);
  const minutes = Math.floor((total % 3600) / 60);
  const seconds = total % 60;
  if (hours > 0) return `${hours} h ${String(minutes).padStart(2, "0")} min`;
  if (minutes > 0) return `${minutes} min ${String(seconds).padStart(2, "0")} s`;
  return `${seconds} s`;
}

/** A fraction 0..1 as a percentage. */
export function formatPercent(fraction: number, digits = 1): string {
  return `${(fraction * 100).toFixed(digits)} %`;
}

export function formatSpeed(mps: number): string {
  return `${nf1.format(mps)} m/s`;
}

export function formatTime(iso: string | null | undefined): string {
  if (!iso) return "–";
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? iso : d.toLocaleString("en-GB", { hour12: false });
}

/** The time of day (hh:mm:ss) of an ISO time stamp. */
export function formatClock(iso: string): string {
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? iso : d.toLocaleTimeString("en-GB", { hour12: false });
}

/** NMEA GGA fix quality as operators know it. */
export function fixLabel(q: number | undefined): { text: string; level: "good" | "warn" | "bad" } {
  switch (q) {
    case 4:
      return { text: "RTK fixed", level: "good" };
    case 5:
      return { text: "RTK float", level: "warn" };
    case 2:
      return { text: "DGPS", level: "warn" };
    case 1:
      return { text: "GPS", level: "warn" };
    case undefined:
      return { text: "no data", level: "bad" };
    default:
      return { text: q === 0 ? "no fix" : `quality ${q}`, level: "bad" };
  }
}

const LINE_DIRECTIONS = ["N–S", "NNE–SSW", "NE–SW", "ENE–WSW", "E–W", "ESE–WNW", "SE–NW", "SSE–NNW"];

/** A swath bearing: degrees clockwise from north (0: lines run north–south, 90: east–west), and the compass
 * directions the lines run in. The planner, the plan form and the map all use this one convention. */
export function formatBearing(deg: number): string {
  const b = ((deg % 180) + 180) % 180;
  return `${b.toFixed(1)}° from north (${LINE_DIRECTIONS[Math.round(b / 22.5) % 8]})`;
}

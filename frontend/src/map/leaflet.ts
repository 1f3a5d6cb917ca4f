// Leaflet with leaflet-geoman: geoman's bundle extends the global `L`, so it is set before geoman loads.

import L from "leaflet";
import "leaflet/dist/leaflet.css";

(window as unknown as { L: typeof L }).L = L;

export default L;

// A "magic window": the phone's or tablet's orientation sets the look, as if the screen were a window
// onto the panorama. The W3C's DeviceOrientationEvent gives the device's attitude as intrinsic
// Z-X'-Y'' angles (alpha about z, beta about x', gamma about y'') from an east-north-up frame; the
// camera looks out of the back of the screen.
//
// Axes (docs/design.md §1): terrell's world has x right (east), y up, z forward (north); its camera x
// right, y up, z forward. The device's frame has x to the screen's right, y to its top, z out of its
// face, so the camera is the device's (x, y, −z): camera → world = P · R(α, β, γ) · Rz(−screen) · C with
// P: (east, north, up) → (x, z, y) and C = diag(1, 1, −1).

import { matmul, orientationAngles } from "./state.js";

const rad = (deg) => (deg * Math.PI) / 180;

const rotationZ = (a) => [[Math.cos(a), -Math.sin(a), 0], [Math.sin(a), Math.cos(a), 0], [0, 0, 1]];
const rotationX = (a) => [[1, 0, 0], [0, Math.cos(a), -Math.sin(a)], [0, Math.sin(a), Math.cos(a)]];
const rotationY = (a) => [[Math.cos(a), 0, Math.sin(a)], [0, 1, 0], [-Math.sin(a), 0, Math.cos(a)]];
const EAST_NORTH_UP_TO_WORLD = [[1, 0, 0], [0, 0, 1], [0, 1, 0]];
const CAMERA_TO_DEVICE = [[1, 0, 0], [0, 1, 0], [0, 0, -1]];

/** The look [yaw, pitch, roll] (degrees) of a device at orientation (alpha, beta, gamma) in degrees,
 * its screen turned by `screenAngle` degrees (screen.orientation.angle), before any yaw offset. */
export function deviceLook(alpha, beta, gamma, screenAngle = 0) {
  const device = matmul(matmul(rotationZ(rad(alpha)), rotationX(rad(beta))), rotationY(rad(gamma)));
  const screen = matmul(device, rotationZ(-rad(screenAngle)));
  return orientationAngles(matmul(matmul(EAST_NORTH_UP_TO_WORLD, screen), CAMERA_TO_DEVICE));
}

/** Follows the device's orientation while on: `onLook([yaw, pitch, roll])` for each reading, the yaw
 * offset so that the view starts where it was (alpha's zero is the device's, not the panorama's). */
export class MagicWindow {
  constructor(onLook) {
    this.onLook = onLook;
    this.active = false;
    this.offset = null;
    this.listener = (event) => this._reading(event);
  }

  /** Whether this device can: an orientation sensor's events and a touch screen. */
  static available() {
    return "DeviceOrientationEvent" in window && window.matchMedia("(pointer: coarse)").matches;
  }

  /** Start (from a tap: iOS asks the user's permission then); `yaw` is where the view looks now. */
  async start(yaw) {
    const Event = window.DeviceOrientationEvent;
    if (typeof Event.requestPermission === "function") {
      const answer = await Event.requestPermission();
      if (answer !== "granted") throw new Error("the motion sensors were not allowed");
    }
    this.startYaw = yaw;
    this.offset = null;
    this.active = true;
    window.addEventListener("deviceorientation", this.listener);
  }

  stop() {
    this.active = false;
    window.removeEventListener("deviceorientation", this.listener);
  }

  /** A drag turns the view about the vertical while the device sets the rest. */
  nudge(yawDeg) {
    if (this.offset !== null) this.offset += yawDeg;
  }

  _reading(event) {
    if (event.alpha === null || event.beta === null || event.gamma === null) return; // no sensor
    const angle = (screen.orientation && screen.orientation.angle) || 0;
    const [yaw, pitch, roll] = deviceLook(event.alpha, event.beta, event.gamma, angle);
    if (this.offset === null) this.offset = this.startYaw - yaw;
    this.onLook([yaw + this.offset, pitch, roll]);
  }
}

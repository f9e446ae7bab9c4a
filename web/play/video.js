// The video layer: the robot's JPEG frames decoded off the main thread into a WebGL texture on a
// full-view grid, undistorted by it: for each vertex of the ideal pinhole view the vertex shader
// evaluates the exact forward lens model (camera.js `distort`) to find the distorted stream pixel
// to sample, so no iterative inverse is needed.
import * as THREE from 'three';

// A grid over the view, drawn at the far plane after the opaque overlay with the depth test, so
// only the pixels that show video are shaded. The lens model is evaluated at the grid's vertices
// and the stream coordinate interpolated between them: software WebGL (SwiftShader) pays for every
// pixel's arithmetic and every triangle. With cells of 1/24 x 1/14 of the view the interpolation
// is within 0.1 px of the exact model for the demo camera, 0.3 px for a strong wide-angle lens
// (k1 = -0.35); the overlay test allows 3.
const GRID = [24, 14];

const VERTEX = /* glsl */ `
uniform vec4 view;        // fx, fy, cx, cy of the ideal view, in drawing-buffer pixels
uniform vec2 viewSize;    // drawing-buffer width, height
uniform vec4 stream;      // fx, fy, cx, cy of the stream
uniform vec2 streamSize;  // width, height of the stream
uniform vec3 radial;      // k1, k2, k3
uniform vec2 tangential;  // p1, p2
varying vec2 streamUv;
void main() {
  // The pixel (top row 0, centres at integers) this vertex lies on.
  vec2 pixel = vec2((position.x + 1.0) * 0.5 * viewSize.x, (1.0 - position.y) * 0.5 * viewSize.y) - 0.5;
  vec2 n = (pixel - view.zw) / view.xy;
  float r2 = dot(n, n);
  float k = 1.0 + r2 * (radial.x + r2 * (radial.y + r2 * radial.z));
  float p1 = tangential.x;
  float p2 = tangential.y;
  vec2 d = n * k + vec2(2.0 * p1 * n.x * n.y + p2 * (r2 + 2.0 * n.x * n.x),
                        p1 * (r2 + 2.0 * n.y * n.y) + 2.0 * p2 * n.x * n.y);
  streamUv = (stream.xy * d + stream.zw + 0.5) / streamSize;
  gl_Position = vec4(position.xy, 1.0, 1.0);
}`;

const FRAGMENT = /* glsl */ `
uniform sampler2D map;
uniform bool hasFrame;
varying vec2 streamUv;
void main() {
  vec2 uv = streamUv;
  if (!hasFrame || uv.x < 0.0 || uv.y < 0.0 || uv.x > 1.0 || uv.y > 1.0) {
    gl_FragColor = vec4(0.06, 0.06, 0.07, 1.0);
  } else {
    gl_FragColor = vec4(texture2D(map, uv).rgb, 1.0);
  }
}`;

// Decoded as WebGL will upload it (as three's ImageBitmapLoader does): not premultiplied, no
// colour-space conversion, so the upload is a plain copy instead of a conversion pass.
/** @type {ImageBitmapOptions} */
const DECODE_OPTIONS = { premultiplyAlpha: 'none', colorSpaceConversion: 'none', imageOrientation: 'none' };

/**
 * Decode JPEG bytes (ArrayBuffer or typed array) off the main thread. `decoder`: 'imagedecoder'
 * gives a VideoFrame from WebCodecs' ImageDecoder, which reads the bytes in place; 'bitmap' an
 * ImageBitmap from `createImageBitmap` of a Blob, which Chromium reads back through the browser
 * process; 'auto' (the default) the first where the browser has ImageDecoder. Both upload as
 * textures and have close(). (bench/browser.py: ImageDecoder halved arrival-to-screen.)
 */
export async function decodeJpeg(bytes, decoder = 'auto') {
  const webCodecs = typeof ImageDecoder !== 'undefined';
  if (webCodecs && (decoder === 'imagedecoder' || decoder === 'auto')) {
    const imageDecoder = new ImageDecoder({ data: bytes, type: 'image/jpeg' });
    try {
      return (await imageDecoder.decode()).image;
    } finally {
      imageDecoder.close();
    }
  }
  return createImageBitmap(new Blob([bytes], { type: 'image/jpeg' }), DECODE_OPTIONS);
}

export class VideoLayer {
  constructor() {
    this.texture = new THREE.Texture();
    this.texture.generateMipmaps = false;
    this.texture.minFilter = THREE.LinearFilter;
    this.texture.magFilter = THREE.LinearFilter;
    this.texture.flipY = false; // ImageBitmaps upload top row first: v = 0 is the image top
    this.texture.colorSpace = THREE.NoColorSpace; // pass the camera's values straight through
    this.texture.premultiplyAlpha = false;
    this.uniforms = {
      map: { value: this.texture },
      hasFrame: { value: false },
      view: { value: new THREE.Vector4(1, 1, 0, 0) },
      viewSize: { value: new THREE.Vector2(1, 1) },
      stream: { value: new THREE.Vector4(1, 1, 0, 0) },
      streamSize: { value: new THREE.Vector2(1, 1) },
      radial: { value: new THREE.Vector3() },
      tangential: { value: new THREE.Vector2() },
    };
    const material = new THREE.ShaderMaterial({
      uniforms: this.uniforms,
      vertexShader: VERTEX,
      fragmentShader: FRAGMENT,
      depthTest: true,
      depthFunc: THREE.LessEqualDepth, // the cleared depth, 1: where nothing opaque was drawn
      depthWrite: false,
    });
    this.mesh = new THREE.Mesh(new THREE.PlaneGeometry(2, 2, ...GRID), material);
    this.mesh.frustumCulled = false;
    this.mesh.renderOrder = 1; // after the opaque overlay, before the transparent one
    this.shown = null; // the bitmap on the texture, closed when the next one replaces it
  }

  /** The stream's calibration: intrinsics {fx, fy, cx, cy, width, height, dist}. */
  setCalibration(intr) {
    const u = this.uniforms;
    u.stream.value.set(intr.fx, intr.fy, intr.cx, intr.cy);
    u.streamSize.value.set(intr.width, intr.height);
    const d = intr.dist ?? {};
    u.radial.value.set(d.k1 ?? 0, d.k2 ?? 0, d.k3 ?? 0);
    u.tangential.value.set(d.p1 ?? 0, d.p2 ?? 0);
  }

  /** The ideal view's intrinsics in drawing-buffer pixels (camera.js `viewIntrinsics`). */
  setView(view) {
    this.uniforms.view.value.set(view.fx, view.fy, view.cx, view.cy);
    this.uniforms.viewSize.value.set(view.width, view.height);
  }

  /** Put a decoded frame on the texture (uploaded by the next render). */
  show(bitmap) {
    if (this.shown && this.shown !== bitmap) this.shown.close();
    this.shown = bitmap;
    this.texture.image = bitmap;
    this.texture.needsUpdate = true;
    this.uniforms.hasFrame.value = true;
  }

  dispose() {
    this.shown?.close();
    this.texture.dispose();
    this.mesh.geometry.dispose();
    this.mesh.material.dispose();
  }
}

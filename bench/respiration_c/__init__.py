"""Respiration sets C and D: a third chest-clip generator, written without reading the skill, its dev
generator (bench/respiration_dev) or the generator of sets A and B, to measure the skill out of family.

What it renders (all choices its own):
- Scene: a casualty lying on the ground as a 3-D parametric body, height fields over the body's own ground
  plane (torso with a super-elliptic cross-section that widens at the chest, neck, ellipsoid head, arms as
  tapered lying limbs at random angles with hands, legs and feet); the upper body (torso, head, arms) and the
  legs are separate parts so the torso can pivot at the hips. Cloth folds are low-pass bumps of the surface
  (larger on plain clothes). Clothing albedo: plaid, stripes, camouflage noise or plain, separately for shirt
  and trousers, with weave grain; skin and hair. An empty crumpled blanket replaces the body in some no-signal
  clips. Ground: gravel, grass (anisotropic blades), concrete (stains, cracks) or rubble (brick and concrete
  chunks with dark gaps).
- Camera: a perspective pinhole 0.8-2.5 m from a point on the torso, 25-72 degrees above the ground, any
  azimuth around the body, rolled +-6 degrees; the field of view spans 0.45-1.3 m at the target (0.15-0.4 m for
  forehead and limb close-ups). Rays are marched through each part's height field in that part's frame, then
  refined by bisection and a secant step (``render.py``). The optics resolve at most 320 px across: wider
  streams (up to 720 px) are that image upscaled, with noise and JPEG at the stream's size.
- Light: Lambertian shading under a sun whose azimuth drifts slowly and passing clouds, plus a sky term that
  favours upward normals; a colour tint; vignetting. Sensor: auto-exposure that follows the scene's mean with
  a lag (so clouds and motion make it drift), slow exposure-target drift, shot and read noise, defocus blur,
  a 2.2 gamma, JPEG (MJPEG-like, per frame) at quality 35-95 or none; on moving clips either a rolling shutter
  (15-33 ms readout, top to bottom) or motion blur (two exposures averaged), or neither. Stamps jitter and
  frames drop; idle camera tremor (a sub-pixel image shift) on every clip.
- Breathing: the chest and belly surfaces move along their normals (height raised by displacement x
  sqrt(1 + |grad h|^2)), chest and belly in a random share with the belly lagging up to 0.3 s, 3-30 mm deep.
  Breaths are built one by one (``breath.py``): half-cosine inhale, a longer-tailed exhale (cosine to a power),
  an end-expiratory rest, with per-breath period, amplitude and inhale-share jitter.
- Families (the names of sets A and B, so ``offfamily.evaluate.figures`` scores them): ``still`` regular 6-40
  /min; ``rocking`` rigid motion at 0.1-1.2 Hz (35 % of clips within 0.75-1.35x the breathing rate; some in
  bouts): the body rolls about its long axis, pivots at the hips, slides side to side, or the camera sways;
  ``shift`` one or two repositionings (3-15 cm, +-10 degrees yaw, +-8 degrees roll) over 0.5-2 s, held after;
  ``irregular`` Cheyne-Stokes (waxing and waning with central pauses), clusters with pauses, alternating slow
  and fast phases with optional pauses, or ataxic; ``apnoea`` regular breathing with one or two 11-18 s pauses;
  ``nosignal`` a mannequin-still body, a forehead or limb close-up, or an empty blanket.
- Truth (``truth.py``): the rate is the count of generated breath cycles between the first and last frame
  (a cycle cut by the clip's ends counted by the share inside) per minute; apnoea spans are the gaps of at
  least 10 s between one breath's end and the next one's start; ``arrhythmic`` is true for the irregular
  family's patterns.
- Cost: a clip's frames x pixels are capped (``spec.clip_cost``) so both sets run in about 10 minutes with two
  processes on this shared 2-core machine; a clip over the cap steps down its frame rate, length or size at
  random, so large frames come with short or slow clips.

Sets (``manifest.py``): C ("before") and D ("after") differ only in their seeds; each manifest keeps every
clip's spec, truth and SHA-256 of its stamps and frames, and evaluation refuses a set the generator no longer
reproduces. Set C printed main's figures before the skill changed; neither set is for tuning.
"""

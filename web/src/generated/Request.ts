// Generated from the Rust type `Request` by ts-rs (cargo test); do not edit.
export type Request = { prompt: string, 
/**
 * A catalog name (`object::CATEGORIES`) or `upload:<file name>` for an object uploaded
 * in the page.
 */
object: string, placement: PlacementRequest, 
/**
 * Uniform object scale.
 */
scale: number, 
/**
 * Joint value of the movable part at the start (radians for doors, metres for drawers).
 */
state: number, 
/**
 * Metres between the object's front and the person, who faces it. Ignored with a
 * `start_pose`.
 */
distance: number, 
/**
 * An explicit start pose instead of the model's standing pose placed `distance` in front.
 */
start_pose?: StartPose, seed: number, 
/**
 * DDIM steps (default: the model's).
 */
steps?: number, 
/**
 * Chained windows.
 */
windows: number, 
/**
 * Classifier-free guidance scale (default: the model's).
 */
guidance?: number, 
/**
 * Refine with diffusion noise optimisation using these settings.
 */
dno?: Partial<DnoConfig>, };

export type PlacementRequest = { x: number, z: number, yaw_deg: number, };

export type StartPose = { root_translation: [number, number, number], 
/**
 * 6 values per joint.
 */
rotations_6d: Array<number>, };

export type DnoConfig = { 
/**
 * DDIM steps of the differentiable solver used while optimising (the paper: 10). Memory
 * grows linearly with it: every step's activations stay alive for the backward pass.
 */
ddim_steps: number, 
/**
 * DDIM steps of the final regeneration from the optimised noise; `None`: `ddim_steps`, so
 * the result is exactly the motion whose losses were optimised.
 */
final_steps: number | null, 
/**
 * Stages in order (the paper: contact, then collision + smoothness).
 */
stages: Array<DnoStage>, 
/**
 * Adam's peak learning rate on the (unit-variance) noise.
 */
learning_rate: number, 
/**
 * Fraction of each stage's iterations spent warming the learning rate up linearly.
 */
warmup_fraction: number, 
/**
 * Cosine decay ends at `learning_rate * final_lr_fraction`.
 */
final_lr_fraction: number, adam_beta1: number, adam_beta2: number, adam_epsilon: number, 
/**
 * After every update, rescale each window's noise to the norm it started with, keeping it
 * on the shell where Gaussian noise lives (the denoiser has never seen anything else).
 */
keep_noise_norm: boolean, 
/**
 * A basis point's nearest surface point is a contact vertex of a hand at a frame when the
 * hand's *predicted* effectors (the model's effector channels) are within this distance
 * (metres). Wider than the data's 2 cm label so that a hand the model places a few
 * centimetres off the handle still gets pulled onto it.
 */
contact_radius_m: number, 
/**
 * Body-mesh vertices the collision loss skins (a farthest-point subset of the mesh).
 */
collision_vertices: number, 
/**
 * Grid nodes along the longest axis of each baked SDF (base, part).
 */
sdf_resolution: number, };

export type DnoStage = { name: string, iterations: number, weights: LossWeights, };

export type LossWeights = { 
/**
 * L_contact: squared distance (m²) from the object's predicted contact vertices to the hands.
 */
contact: number, 
/**
 * L_collision: penetration depth (m) of body vertices into base and part, per vertex.
 */
collision: number, 
/**
 * L_smooth: distance (m) each global joint moves from one model frame to the next.
 */
smooth: number, };

// Generated from the Rust type `Progress` by ts-rs (cargo test); do not edit.
export type Progress = { "phase": "text" } | { "phase": "sampling", step: number, of: number, } | { "phase": "dno", of: number, iteration: number, stage: number, stage_name: string, learning_rate: number, 
/**
 * The stage's weighted sum.
 */
total: number, contact: number, collision: number, smooth: number, };

use shellflip::control::swing::{Swing, SwingGains};
use shellflip::env::{Env, EnvConfig};
use shellflip::robot::Robot;
use shellflip::rollout::run_episode;
use shellflip::sim::Model;
fn main() {
    let model = Model::from_xml_file("mjcf/robot.xml").unwrap();
    let robot = Robot::new(&model).unwrap();
    println!("{:?}", robot);
    println!("mass {}", Robot::total_mass(&model));
    let mut env = Env::new(&model, &robot, EnvConfig::default()).unwrap();
    let mut c = Swing::new(SwingGains::default());
    for seed in 0..10 {
        let tr = run_episode(&mut env, &mut c, 0, seed).unwrap();
        let maxphi = tr.samples.iter().map(|s| s.obs.phi.abs()).fold(0.0, f64::max);
        println!("seed {seed} events {:?} maxphi {:.2} last {:?}", tr.events, maxphi, tr.samples.last().unwrap().obs);
    }
}

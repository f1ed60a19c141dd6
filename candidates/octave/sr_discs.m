function r = sr_discs(m, k, variant, on_misalignment)
% SR_DISCS  Disc angles, rates and moments (dummy-plane construction), discs d = 0..5 between
% body d and body d+1 (disc 5 = L5/pelvis); row d+1 of every output.
%   r = sr_discs(m, k)                      correct decomposition, error if misaligned
%   r = sr_discs(m, k, variant, 'report')   variant 'twist_before_planar' / 'reversed_normal'
%                                           (the deliberately wrong ones of task 10.2)
% Per disc: dummy plane P0 = R_(d+1) R1(lam_d - lam_(d+1)); Q = P0' R_d; planar angle phi
% between the plane's and the body's axes 3, about n = z_P x z_B / |.|, removed by the Rodrigues
% rotation S = cos(phi) I + [c]x + c c'/(1 + cos(phi)), c = e3 x (Q e3) (plane coordinates);
% twist psi = atan2((S'Q)(2,1), (S'Q)(1,1)); misalignment = max |P0 S R3(psi) - R_d|,
% tolerance eps (128 + 32/(1 + cos(phi))). Moment on body d (in N):
%   M_d = -IVD [IKp phi n + IKt psi z_B + IDp w_perp + IDt (w_r . z_B) z_B],
% w_r = omega_d - omega_(d+1) (pelvis omega = 0), w_perp = w_r - (w_r . z_B) z_B.
if nargin < 3, variant = ''; end
if nargin < 4, on_misalignment = 'raise'; end
names = {'body 0', 'L1', 'L2', 'L3', 'L4', 'L5', 'pelvis'};
r.planar_vector = zeros(6, 3); r.twist = zeros(6, 1); r.moments = zeros(6, 3);
r.misalignment = zeros(6, 1); r.tolerance = zeros(6, 1);
r.planar_angle = zeros(6, 1); r.planar_angle_rate = zeros(6, 1);
omega = [k.omega, zeros(3, 1)];
for d = 1:6
  dl = m.lam(d) - m.lam(d+1);
  P0 = k.R(:, :, d+1) * [1 0 0; 0 cos(dl) -sin(dl); 0 sin(dl) cos(dl)];
  Rd = k.R(:, :, d);
  Q = P0.' * Rd;
  cx = -Q(2, 3); cy = Q(1, 3); cphi = Q(3, 3);
  sphi = hypot(cx, cy);
  phi = atan2(sphi, cphi);
  kk = 1 + cphi;
  S = [cphi + cx * cx / kk, cx * cy / kk, cy;
       cx * cy / kk, cphi + cy * cy / kk, -cx;
       -cy, cx, cphi];
  Tw = S.' * Q;
  psi = atan2(Tw(2, 1), Tw(1, 1));
  rr = hypot(Tw(1, 1), Tw(2, 1));
  cpsi = Tw(1, 1) / rr; spsi = Tw(2, 1) / rr;
  switch variant
    case 'twist_before_planar'      % twist between the UNTURNED plane's and the body's axes 1
      psi = atan2(Q(2, 1), Q(1, 1)); cpsi = cos(psi); spsi = sin(psi);
    case 'reversed_normal'          % planar rotation about z_B x z_P
      S(1, 3) = -S(1, 3); S(2, 3) = -S(2, 3); S(3, 1) = -S(3, 1); S(3, 2) = -S(3, 2);
  end
  R3 = [cpsi -spsi 0; spsi cpsi 0; 0 0 1];
  r.misalignment(d) = max(max(abs(P0 * S * R3 - Rd)));
  r.tolerance(d) = eps * (128 + 32 / (1 + cphi));
  cN = cx * P0(:, 1) + cy * P0(:, 2);          % = sin(phi) n, in N
  if sphi > 0
    ratio = phi / sphi; n = cN / sphi;
  else
    ratio = 1; n = Rd(:, 1);
  end
  phin = ratio * cN;
  z = Rd(:, 3);
  w = omega(:, d) - omega(:, d+1);
  tw = w.' * z;
  r.planar_vector(d, :) = phin.';
  r.twist(d) = psi;
  r.planar_angle(d) = phi;
  r.planar_angle_rate(d) = w.' * n;
  if m.IVD
    r.moments(d, :) = -(m.IKp * phin + m.IDp * w + (m.IKt * psi + (m.IDt - m.IDp) * tw) * z).';
  end
end
bad = find(~(r.misalignment <= r.tolerance));
if strcmp(on_misalignment, 'raise') && ~isempty(bad)
  parts = arrayfun(@(d) sprintf('disc %d (%s–%s): misalignment %.3e > tolerance %.3e', d-1, ...
                   names{d+1}, names{d}, r.misalignment(d), r.tolerance(d)), bad(:).', ...
                   'UniformOutput', false);
  error('sr:discs', 'dummy plane not aligned with its body: %s', strjoin(parts, '; '));
end
end

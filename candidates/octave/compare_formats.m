function compare_formats(export_dir, out_json)
% COMPARE_FORMATS  How exactly Octave reads the export's .json against its .mat.
%   compare_formats('oracle_export')            prints, over every inputs/task_*.json, how many
%                                               doubles jsondecode reads differently from load()
%   compare_formats('oracle_export', 'enc.json') also writes jsonencode of every .mat input
%                                               (to check what jsonencode writes, from outside)
files = dir(fullfile(export_dir, 'inputs', 'task_*.json'));
n = 0; nfiles = 0; differ = 0; maxulp = 0; enc = struct();
for f = 1:numel(files)
  stem = files(f).name(1:end-5);
  j = jsondecode(fileread(fullfile(export_dir, 'inputs', files(f).name)));
  if ~isstruct(j) || isempty(fieldnames(j)), continue; end      % a task without inputs
  m = load(fullfile(export_dir, 'inputs', [stem '.mat']));
  nfiles = nfiles + 1;
  names = fieldnames(m);
  for i = 1:numel(names)
    a = m.(names{i});
    if ~isfloat(a) || ~isfield(j, names{i}), continue; end
    b = j.(names{i});
    if ~isfloat(b) || numel(b) ~= numel(a), continue; end
    a = a(:); b = reshape(permute_like(b, size(m.(names{i}))), [], 1);
    n = n + numel(a);
    d = a ~= b;
    differ = differ + sum(d);
    if any(d)
      maxulp = max(maxulp, max(abs(a(d) - b(d)) ./ eps(a(d))));   % in units in the last place
    end
    enc.([stem '__' names{i}]) = m.(names{i});
  end
end
printf('jsondecode vs load over %d task input files: %d of %d doubles differ (%.1f %%), by at most %g ulp\n', ...
       nfiles, differ, n, 100 * differ / max(n, 1), maxulp);
if nargin > 1
  fid = fopen(out_json, 'w'); fputs(fid, jsonencode(enc)); fclose(fid);
end
end

function b = permute_like(b, sz)
% jsondecode gives an n-by-1 column for a flat list, as load gives a vector; matrices agree
if isvector(b) && numel(sz) == 2 && any(sz == 1), b = reshape(b, sz); end
end
